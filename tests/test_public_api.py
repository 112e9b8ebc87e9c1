"""Every name of ``musclebench.__all__`` resolves in a fresh interpreter (the lazy ones
included) and is listed by ``dir(musclebench)``."""
import subprocess
import sys


def test_every_public_name_resolves_in_a_fresh_interpreter():
    code = ("import musclebench as mb\n"
            "missing = [n for n in mb.__all__ if getattr(mb, n, None) is None]\n"
            "assert not missing, missing\n"
            "assert set(mb.__all__) <= set(dir(mb))\n"
            "assert callable(mb.compare) and callable(mb.profile) and callable(mb.recover)\n"
            "print(len(mb.__all__))\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert int(proc.stdout) >= 30


def test_notebook_friendly_names_in_a_fresh_interpreter():
    code = ("import musclebench as mb\n"
            "import musclebench.fit.problem as fp\n"
            "assert mb.FitProblem is fp.FitProblem and 'FitProblem' in mb.__all__\n"
            "combos = mb.combinations()\n"
            "assert isinstance(combos, list) and len(combos) == len(list(combos)) > 0\n"
            "assert len(mb.combinations(activation=['hatze'])) < len(combos)\n"
            "print(len(combos))\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert int(proc.stdout) >= 2


def test_subpackages_are_attributes_in_a_fresh_interpreter():
    code = ("import sys\n"
            "import musclebench as mb\n"
            "assert 'musclebench.data' not in sys.modules  # lazily\n"
            "assert mb.data.load_dataset is mb.load_dataset\n"
            "for name in mb.SUBPACKAGES:\n"
            "    assert getattr(mb, name).__name__ == 'musclebench.' + name, name\n"
            "    assert name in dir(mb)\n"
            "assert mb.comparison.compare is mb.compare\n"
            "assert not hasattr(mb, 'no_such_module')\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr
