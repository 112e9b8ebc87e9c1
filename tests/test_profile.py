"""Profile likelihoods: a parameter the model does not use is flat, a determined one is
identifiable with an interval containing the truth, and the interval of a quadratic profile
matches the standard error."""
import math

import pytest

import musclebench as mb
from musclebench import hookimpl, param
from musclebench.data.literature import fixed_parameters
from musclebench.data.synthetic import synthetic_dataset
from musclebench.profile_likelihood import THRESHOLD_95, profile, threshold
from musclebench.registry import build_registry
from musclebench_plugins.activation.zajac import Zajac, ZajacParameters

TRUTH = "zajac/haeufle2014/haeufle2014"


class UnusedParameters(ZajacParameters):
    unused: float = param(1.0, 0.1, 10.0, "1", "enters no law")


class ZajacUnused(Zajac):
    """Zajac activation with a parameter that no law reads."""

    name = "zajac-unused"
    Parameters = UnusedParameters
    fitted_by_default = ("q0", "tau", "beta", "unused")


class Plugin:
    __name__ = "unused-parameter-plugin"

    @hookimpl
    def register_submodels(self, register):
        register(ZajacUnused())


@pytest.fixture(scope="module")
def dataset():
    meta = dict(name="profile", description="test", citation="none", provenance="test",
                species="pig", muscle="x", fixed_parameters=fixed_parameters("piglet", TRUTH))
    return synthetic_dataset(TRUTH, {"a": 0.0560, "b": 0.0640, "c": 0.0664}, meta,
                             preset="piglet", dt=5e-3, noise_sd=0.05, seed=3,
                             on_delay=(0.0, 0.0), off_delay=(0.0, 0.0))  # nominal = true


@pytest.fixture(scope="module")
def result(dataset, tmp_path_factory):
    reg = build_registry(extra_plugins=[Plugin()])
    comb = mb.combination("zajac-unused", "haeufle2014", "haeufle2014", registry=reg)
    settings = dict(starts=2, max_starts=2, switching="fixed",
                    fit=["activation.tau", "activation.beta", "activation.unused"])
    out = tmp_path_factory.mktemp("profile")
    return profile(dataset, comb, points=8, jobs=2, output=out, **settings), out, comb, settings


def test_unused_parameter_is_flat(result):
    res = result[0]
    unused = res.profiles["activation.unused"]
    assert unused.kind == "flat" and unused.interval == (None, None)
    # the exact Jacobian's column of it is zero: no standard error, and the others keep theirs
    assert res.fit.insensitive == ["activation.unused"]
    assert res.fit.stderr["activation.unused"] is None
    assert res.fit.stderr["activation.tau"] > 0 and res.fit.stderr["activation.beta"] > 0
    assert unused.ends == ("bound", "bound")  # walked to both bounds without crossing
    assert max(p.deviance for p in unused.points) < 1e-3


def test_determined_parameter_is_identifiable_with_the_truth_inside(result, dataset):
    res = result[0]
    truth = dataset.truth.parameters["activation.tau"]
    tau = res.profiles["activation.tau"]
    assert tau.kind == "identifiable" and tau.ends == ("crossed", "crossed")
    lo, hi = tau.interval
    assert lo < truth < hi
    # the profile is nearly quadratic: its half-width is about 1.96 corrected standard errors
    se = res.fit.stderr["activation.tau"]  # scaled by sqrt(N/N_eff), as the deviance
    assert se == pytest.approx(res.fit.stderr_naive["activation.tau"]
                               * math.sqrt(res.fit.n_points / res.fit.n_eff), rel=1e-12)
    assert (hi - lo) / 2 == pytest.approx(math.sqrt(THRESHOLD_95) * se, rel=0.25)
    # every grid point inside the interval lies below the threshold, those outside above
    for p in tau.points:
        assert (p.deviance < THRESHOLD_95) == (lo <= p.value <= hi) or \
            abs(p.deviance - THRESHOLD_95) < 0.2


def test_resume_reuses_saved_profiles(result, dataset):
    res, out, comb, settings = result
    files = sorted((out / "profiles").glob("*.json"))
    assert [f.name for f in files] == ["activation.beta.json", "activation.tau.json",
                                       "activation.unused.json"]
    seen = []
    again = profile(dataset, comb, points=8, jobs=1, output=out, resume=True,
                    progress=lambda done, total, prof: seen.append(prof.seconds), **settings)
    assert again.profiles["activation.tau"].interval == res.profiles["activation.tau"].interval
    assert len(seen) == 3 and seen == [res.profiles[n].seconds for n in res.profiles]


def test_unknown_parameter_is_named(result, dataset):
    _, _, comb, settings = result
    with pytest.raises(mb.MusclebenchError, match="ce.F_max.*not a free model parameter"):
        profile(dataset, comb, parameters=["ce.F_max"], **settings)


def test_thresholds_are_chi_square_quantiles():
    # table values: chi2(1) 0.95 = 3.841, chi2(11) 0.95 = 19.675, chi2(1) 0.99 = 6.635
    assert threshold(0.95, 1) == pytest.approx(3.841, abs=1e-3) == THRESHOLD_95
    assert threshold(0.95, 11) == pytest.approx(19.675, abs=1e-3)
    assert threshold(0.99, 1) == pytest.approx(6.635, abs=1e-3)
    with pytest.raises(mb.MusclebenchError, match="--level"):
        threshold(1.5)


def test_cli_writes_every_output_and_names_bad_input(dataset, tmp_path):
    from conftest import run_cli
    from musclebench.data.dataset import write_dataset

    path = tmp_path / "data"
    write_dataset(dataset, path)
    out = tmp_path / "out"
    args = ["profile", str(path), "--combination", TRUTH, "--parameter", "activation.tau",
            "--fit", "activation.tau", "activation.beta", "--switching", "fixed",
            "--starts", "1", "--points", "4", "--simultaneous"]
    proc = run_cli([*args, "--output", str(out)], timeout=300)
    assert proc.returncode == 0, proc.stderr
    for name in ("profile.json", "profile.csv", "intervals.csv", "report.md",
                 "figures/activation.tau.png", "profiles/activation.tau.json"):
        assert (out / name).is_file(), name
    blob = __import__("json").loads((out / "profile.json").read_text())
    assert blob["simultaneous"] is True and blob["threshold"] == pytest.approx(3.841, abs=1e-3)
    assert blob["intervals"][0]["kind"] == "identifiable"
    assert "provenance" in blob
    # bad input: a clear message naming the option, non-zero exit, no traceback
    bad = run_cli(["profile", str(path), "--combination", "hatze/haeufle2014"])
    assert bad.returncode != 0 and "--combination" in bad.stderr
    assert "Traceback" not in bad.stderr
    bad = run_cli([*args[:4], "--parameter", "ce.F_max", "--starts", "1", "--switching",
                   "fixed", "--fit", "activation.tau"])
    assert bad.returncode != 0 and "ce.F_max" in bad.stderr and "Traceback" not in bad.stderr
