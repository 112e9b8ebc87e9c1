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
