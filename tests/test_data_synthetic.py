"""The embedded synthetic default regenerates byte for byte and matches its recorded truth."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from musclebench.data import load_dataset, write_dataset
from musclebench.data.literature import LITERATURE_PARAMETERS
from musclebench.data.synthetic import piglet_synthetic

EMBEDDED = Path(__file__).parents[1] / "datasets" / "piglet"
REGEN = "regenerate with `musclebench datasets generate-piglet datasets/piglet`"


@pytest.fixture(scope="module")
def regenerated(tmp_path_factory):
    out = tmp_path_factory.mktemp("piglet")
    write_dataset(piglet_synthetic(), out)
    return out


def test_regenerates_byte_identical(regenerated):
    for name in ("dataset.toml", "trials.csv"):
        committed = (EMBEDDED / name).read_bytes()
        assert (regenerated / name).read_bytes() == committed, f"{name} differs; {REGEN}"


def test_embedded_contents():
    ds = load_dataset(EMBEDDED)
    assert ds.synthetic and "SYNTHETIC" in ds.metadata.description
    assert [round(t.l_mtc * 1000, 1) for t in ds.trials] == [52.3, 54.1, 56.0, 57.8, 61.5, 63.3,
                                                             66.4, 67.7]
    assert all(t.n_points == 1501 for t in ds.trials)
    assert np.allclose(np.diff(ds.trials[0].time), 1e-3)
    p = ds.protocol
    assert (p.t_on, p.t_off, p.t_end) == (0.1, 1.1, 1.5)
    assert ds.preset == "piglet"
    assert set(ds.fixed_parameters) == set(LITERATURE_PARAMETERS)
    assert ds.fixed_parameters["series.l_SEE0"] == 0.045 and ds.fixed_parameters["ce.F_max"] == 30
    truth = ds.truth
    assert truth.combination == "hatze/haeufle2014/haeufle2014" and truth.noise_sd == 0.05
    assert truth.seed == 2016 and truth.parameters["activation.m"] == 11.3
    assert len(truth.parameters) == 25
    for tr in ds.trials:
        sw = truth.switching[tr.id]
        assert 0.003 - 1e-12 <= sw.t_on - 0.1 <= 0.008 + 1e-12
        assert 0.002 - 1e-12 <= sw.t_off - 1.1 <= 0.010 + 1e-12


def test_embedded_agrees_with_truth():
    """Residuals against the recorded truth are noise of the recorded sd (MODEL.md §8 too)."""
    import musclebench as mb

    ds = load_dataset(EMBEDDED)
    comb = mb.combination(*ds.truth.combination.split("/"))
    params = comb.parameters(values=ds.truth.parameters)
    tr = ds.trial("h100")
    sw = ds.truth.switching["h100"]
    sim = mb.simulate_ice(comb, params, tr.l_mtc, mb.Protocol(sw.t_on, sw.t_off, 1.5),
                          times=tr.time)
    resid = tr.force - sim.F_MTC
    assert abs(resid.std() - 0.05) < 0.005 and abs(resid.mean()) < 0.01
    # the noise-free model at 1.09 s matches MODEL.md §8 to within the small on-delay effect
    assert abs(sim.F_MTC[1090] - 27.403) < 0.3


def test_other_seed_differs():
    a, b = piglet_synthetic(2016), piglet_synthetic(7)
    assert a.truth.switching != b.truth.switching
    assert not np.array_equal(a.trials[0].force, b.trials[0].force)
