"""Third-party laws: compiled like the built-ins, never stale, never silently wrong.

- a law numba cannot compile runs uncompiled with one warning naming the sub-model, the
  function and the compiler's reason, and gives the correct forces;
- a law that returns NaN or a negative force stops the ICE with a message naming the sub-model,
  its law and the value; in a comparison that combination is a failed row with this reason and
  the rest completes;
- editing a law in an installed plugin changes the result of the next run (the kernel cache is
  keyed on the law's source).
"""
from __future__ import annotations

import fractions
import json
import warnings

import numpy as np
import pytest

import musclebench as mb
from musclebench import hookimpl
from musclebench.comparison import compare
from musclebench.errors import SimulationError
from musclebench.kernel import KernelCompileWarning, kernel_for
from musclebench.model.combination import Combination
from musclebench.registry import build_registry
from musclebench.simulate import simulate_ice
from musclebench_plugins.activation.zajac import Zajac
from musclebench_plugins.eccentric.exponential import Exponential

from conftest import run_cli

TIMES = np.round(np.arange(0, 1.5, 0.01), 12)


def _builtin(role, name):
    return mb.get_registry().get(role, name)


def _combination(activation=None, eccentric=None, series=None):
    return Combination(activation or _builtin("activation", "zajac"),
                       eccentric or _builtin("eccentric", "haeufle2014"),
                       series or _builtin("series", "haeufle2014"),
                       presets=mb.get_registry().presets)


class FractionZajac(Zajac):
    """Zajac's law written with fractions.Fraction, which numba cannot compile."""

    name = "fraction-zajac"

    @staticmethod
    def derivative(x, sigma, l_ce, ce, p):
        one = float(fractions.Fraction(1, 1))
        dq = x[0] - p.q0
        return (one * (sigma - sigma * (1.0 - p.beta) * dq - p.beta * dq) / p.tau,)


def test_uncompilable_law_warns_once_and_is_correct():
    comb = _combination(activation=FractionZajac())
    p = comb.parameters("piglet")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        got = simulate_ice(comb, p, 0.0615, times=TIMES).F_MTC
        again = simulate_ice(comb, p, 0.0615, times=TIMES).F_MTC
    msgs = [str(w.message) for w in caught if issubclass(w.category, KernelCompileWarning)]
    assert len(msgs) == 1, msgs
    assert "fraction-zajac" in msgs[0] and "FractionZajac.derivative" in msgs[0]
    assert "uncompiled" in msgs[0] and ("Fraction" in msgs[0] or "Untyped" in msgs[0]), msgs[0]
    assert not kernel_for(comb).compiled
    ref = _combination()
    expected = simulate_ice(ref, ref.parameters("piglet"), 0.0615, times=TIMES).F_MTC
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(got, again)


class NaNBranch(Exponential):
    name = "nan-branch"

    @staticmethod
    def force(v, q, fisom, a_rel, b_rel, ce, p):
        return q * fisom * (1.0 + v) if v < 0.004 else float("nan")


class NegativeSEE(type(_builtin("series", "haeufle2014"))):
    name = "negative-see"

    @staticmethod
    def see_force(l_see, p):
        return -1.0 if l_see > p.l_SEE0 else 0.0


@pytest.mark.parametrize("sub, words", [
    (dict(eccentric=NaNBranch()), ["eccentric sub-model 'nan-branch'", "NaNBranch.force",
                                   "returned NaN", "t = "]),
    (dict(series=NegativeSEE()), ["series sub-model 'negative-see'", "NegativeSEE.see_force",
                                  "returned -1", "SEE force"]),
])
def test_invalid_law_value_is_named(sub, words):
    comb = _combination(**sub)
    with pytest.raises(SimulationError) as info:
        simulate_ice(comb, comb.parameters("piglet"), 0.0615, times=TIMES)
    msg = str(info.value)
    for w in words:
        assert w in msg, (w, msg)
    assert "asymptote" not in msg  # not blamed on the undamped model


class NaNPlugin:
    __name__ = "nan-plugin"

    @hookimpl
    def register_submodels(self, register):
        register(NaNBranch())


def test_nan_law_is_a_failed_row_and_the_rest_completes():
    reg = build_registry(extra_plugins=[NaNPlugin()])
    ds = mb.load_dataset(mb.data.default_dataset_path()).subset(["h100"])
    ranking = compare(ds, activation=["zajac"], eccentric=["haeufle2014", "nan-branch"],
                      series=["haeufle2014"], registry=reg, fit=["ce.A_rel0"],
                      switching="fixed", starts=1, max_nfev=5, jobs=1)
    rows = {r["combination"]: r for r in ranking.rows}
    bad = rows["zajac/nan-branch/haeufle2014"]
    assert bad["status"] == "failed" and "NaNBranch.force" in bad["message"]
    assert "returned NaN" in bad["message"]
    assert rows["zajac/haeufle2014/haeufle2014"]["status"] == "ok"


PLUGIN = '''
from musclebench import hookimpl
from musclebench_plugins.activation.zajac import Zajac

RATE = {rate}


class Edited(Zajac):
    name = "edited"

    @staticmethod
    def derivative(x, sigma, l_ce, ce, p):
        dq = x[0] - p.q0
        return (RATE * (sigma - sigma * (1.0 - p.beta) * dq - p.beta * dq) / p.tau,)


@hookimpl
def register_submodels(register):
    register(Edited())
'''


@pytest.mark.slow
def test_editing_an_installed_law_changes_the_next_run(tmp_path):
    """The kernel cache is keyed on the law's source and the constants it reads: after an edit
    the next run compiles anew and gives the edited law's forces, never the stale ones."""
    site = tmp_path / "site"
    site.mkdir()
    info = site / "edited_plugin-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: edited-plugin\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[musclebench.plugins]\nedited = mb_edited\n")
    env = {"PYTHONPATH": str(site), "MUSCLEBENCH_CACHE_DIR": str(tmp_path / "cache")}
    args = ["simulate", "--activation", "edited", "--l-mtc", "0.0615", "--dt", "0.05",
            "--format", "json"]
    forces = []
    for rate in (1.0, 0.5, 1.0):
        (site / "mb_edited.py").write_text(PLUGIN.format(rate=rate))
        proc = run_cli(args, env_extra=env, timeout=300)
        assert proc.returncode == 0, proc.stderr
        forces.append(np.array(json.loads(proc.stdout)["columns"]["F_MTC"]))
    # half the rate is a different ICE; going back gives the first one again
    assert np.max(np.abs(forces[0] - forces[1])) > 0.5
    np.testing.assert_array_equal(forces[0], forces[2])
    # and the first equals the built-in Zajac
    comb = mb.combination("zajac", "haeufle2014", "haeufle2014")
    ref = simulate_ice(comb, comb.parameters("piglet"), 0.0615, dt=0.05).F_MTC
    np.testing.assert_allclose(forces[0], ref, rtol=0, atol=1e-9)
