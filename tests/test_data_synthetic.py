"""The embedded synthetic default: reproducible, and correct against independent expectations.

- Reproducibility: regenerating it gives the committed files byte for byte. That shows only that
  the generator is deterministic and unchanged, not that its data are right.
- Correctness: the regenerated data are the recorded truth, simulated again, plus white noise of
  the recorded sd; and the data themselves (no simulation) sit at the F_MTC values of
  docs/model.md §8 on the plateau before switch-off.
"""
from __future__ import annotations

import math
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


def test_regeneration_is_reproducible_byte_for_byte(regenerated):
    """A reproducibility test (the generator is deterministic and unchanged), not a correctness
    test: correctness is checked against independent expectations below."""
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


#: docs/model.md §8: F_MTC [N] at 1.09 s of the eight piglet ICEs, Hatze with standard values.
F_109 = (3.185, 6.638, 11.736, 17.445, 27.403, 29.344, 32.944, 38.291)


def test_regenerated_data_are_truth_plus_recorded_noise(regenerated):
    """For every trial, data − (recorded truth simulated again) is white noise of the recorded sd.
    Tolerances are four standard errors for n = 1501 samples of N(0, σ = 0.05 N): the sample sd
    within σ ± 4σ/√(2n) = ±0.0037 N, the mean within 4σ/√n = 0.0052 N, the lag-1
    autocorrelation within 4/√n = 0.10 (noise added to a smooth curve; a misaligned truth or
    switching time would leave structure in the residuals)."""
    import musclebench as mb

    ds = load_dataset(regenerated)
    truth = ds.truth
    sd = truth.noise_sd
    comb = mb.combination(*truth.combination.split("/"))
    params = comb.parameters(values=truth.parameters)
    pooled = []
    for tr in ds.trials:
        sw = truth.switching[tr.id]
        sim = mb.simulate_ice(comb, params, tr.l_mtc, mb.Protocol(sw.t_on, sw.t_off, 1.5),
                              times=tr.time)
        resid = tr.force - sim.F_MTC
        n = resid.size
        assert abs(resid.std(ddof=1) - sd) <= 4 * sd / math.sqrt(2 * n), tr.id
        assert abs(resid.mean()) <= 4 * sd / math.sqrt(n), tr.id
        r = resid - resid.mean()
        assert abs(float(r[:-1] @ r[1:]) / float(r @ r)) <= 4 / math.sqrt(n), tr.id
        pooled.append(resid)
    allres = np.concatenate(pooled)
    assert abs(allres.std(ddof=1) - sd) <= 4 * sd / math.sqrt(2 * allres.size)  # ±0.0013 N


def test_regenerated_plateau_matches_model_md(regenerated):
    """No simulation: the mean of the data over 1.06–1.09 s (31 samples) is docs/model.md's
    F_MTC(1.09 s) for each length. Tolerance 0.05 N: four standard errors of a 31-sample mean of
    N(0, 0.05 N) noise (0.036 N) plus 0.014 N for the noise-free force still rising across the
    window (window mean − F(1.09 s) ≥ −0.007 N at 63.3 mm) and the truth's 3–8 ms on-delay
    (≤ 0.0034 N at 1.09 s)."""
    ds = load_dataset(regenerated)
    assert [round(t.l_mtc * 1000, 1) for t in ds.trials] == [52.3, 54.1, 56.0, 57.8, 61.5, 63.3,
                                                             66.4, 67.7]
    for tr, ref in zip(ds.trials, F_109):
        window = (tr.time > 1.06 - 1e-9) & (tr.time < 1.09 + 1e-9)
        assert window.sum() == 31
        assert abs(tr.force[window].mean() - ref) <= 0.05, (tr.id, tr.force[window].mean(), ref)


def test_other_seed_differs():
    a, b = piglet_synthetic(2016), piglet_synthetic(7)
    assert a.truth.switching != b.truth.switching
    assert not np.array_equal(a.trials[0].force, b.trials[0].force)
