"""Model recovery: replicates from each fitted combination (its curves plus the data's
block-resampled residuals), every combination refitted, winners counted."""
import numpy as np
import pytest

import musclebench as mb
from musclebench.comparison import compare
from musclebench.data.literature import fixed_parameters
from musclebench.data.synthetic import synthetic_dataset
from musclebench.recovery import recover

TRUTH = "hatze/haeufle2014/haeufle2014"
OTHER = "zajac/haeufle2014/haeufle2014"
FIT = ["ce.A_rel0", "eccentric.S_e", "activation.q0"]


@pytest.fixture(scope="module")
def setup():
    meta = dict(name="recovery", description="test", citation="none", provenance="test",
                species="pig", muscle="x", fixed_parameters=fixed_parameters("piglet", TRUTH))
    ds = synthetic_dataset(TRUTH, {"a": 0.0560, "b": 0.0664}, meta, preset="piglet", dt=5e-3,
                           noise_sd=0.05, seed=8, on_delay=(0.0, 0.0), off_delay=(0.0, 0.0))
    combos = [mb.combination(*TRUTH.split("/")), mb.combination(*OTHER.split("/"))]
    ranking = compare(ds, combos=combos, starts=2, max_starts=2, switching="fixed", fit=FIT,
                      jobs=2)
    return ds, combos, ranking


def test_two_clearly_different_combinations_give_the_identity(setup):
    ds, combos, ranking = setup
    res = recover(ds, ranking, combos, replicates=2, seed=3, jobs=2)
    assert res.generators == [TRUTH, OTHER] and res.combinations == [TRUTH, OTHER]
    assert np.array_equal(res.matrix(), np.array([[2, 0], [0, 2]]))
    assert res.confused() == {}
    assert res.recovered(TRUTH) == res.recovered(OTHER) == 1.0
    assert res.sentences()[0].endswith(f"{TRUTH}, {OTHER}")


def test_replicates_depend_on_the_seed_only(setup):
    ds, combos, ranking = setup
    a = recover(ds, ranking, combos, replicates=1, seed=5, generators=[OTHER], jobs=1)
    b = recover(ds, ranking, combos, replicates=1, seed=5, generators=[OTHER], jobs=2)
    assert a.winners == b.winners and a.matrix().tolist() == b.matrix().tolist()


def test_unknown_generator_is_named(setup):
    ds, combos, ranking = setup
    with pytest.raises(mb.MusclebenchError, match="hatze/exponential/undamped"):
        recover(ds, ranking, combos, generators=["hatze/exponential/undamped"])


def test_cli_writes_the_matrix_and_names_bad_input(setup, tmp_path):
    import json

    from conftest import run_cli
    from musclebench.data.dataset import write_dataset

    ds, _, _ = setup
    path = tmp_path / "data"
    write_dataset(ds, path)
    out = tmp_path / "out"
    args = ["recover", str(path), "--activation", "hatze,zajac", "--eccentric", "haeufle2014",
            "--series", "haeufle2014", "--switching", "fixed", "--fit", *FIT, "--starts", "2",
            "--max-starts", "2", "--replicates", "1"]
    proc = run_cli([*args, "--output", str(out)], timeout=300)
    assert proc.returncode == 0, proc.stderr
    blob = json.loads((out / "recovery.json").read_text())
    assert blob["matrix"] == [[1, 0], [0, 1]] and "provenance" in blob
    assert (out / "confusion.csv").read_text().splitlines()[0] == f"generating,{TRUTH},{OTHER}"
    assert (out / "figures" / "confusion.png").stat().st_size > 5000
    bad = run_cli([*args[:2], "--replicates", "0"])
    assert bad.returncode != 0 and "--replicates" in bad.stderr and "Traceback" not in bad.stderr


def test_an_interrupted_recovery_resumes_from_its_saved_refits(setup, tmp_path):
    """Every finished refit is saved with a fingerprint; a rerun reuses them (same matrix, no
    refit run), and one whose inputs changed (another seed) runs again."""
    import musclebench.bootstrap as boot

    ds, combos, ranking = setup
    first = recover(ds, ranking, combos, replicates=1, seed=3, output=tmp_path)
    saved = sorted(p.name for p in (tmp_path / "recovery").glob("*.json"))
    assert len(saved) == 4  # 2 generators x 1 replicate x 2 refitted combinations
    assert saved[0].startswith("hatze__haeufle2014__haeufle2014.0.")
    (tmp_path / "recovery" / saved[-1]).unlink()  # as if interrupted before the last refit
    ran = []
    real = boot.fit_combination

    def counting_fit(*args):
        ran.append(args[1].name)
        return real(*args)

    import pytest as _pytest

    with _pytest.MonkeyPatch.context() as mp:
        mp.setattr(boot, "fit_combination", counting_fit)
        again = recover(ds, ranking, combos, replicates=1, seed=3, output=tmp_path,
                        resume=True)
        assert len(ran) == 1  # only the missing refit
        assert again.winners == first.winners
        other = recover(ds, ranking, combos, replicates=1, seed=4, output=tmp_path,
                        resume=True)
        assert len(ran) == 1 + 4  # another seed: other replicates, nothing reused
    assert other.generators == first.generators
