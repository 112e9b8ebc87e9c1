"""Adversarial corpus, part 5: hostile sub-model laws and the kernel around them.

No law behaviour gives a wrong number with exit 0, and the compiled kernel and the same source
uncompiled give the same outcome (result, or the same message):

- a law that raises stops its ICE with the message naming the sub-model, the law and the
  exception (the compiled kernel cannot propagate it, numba prints it and returns 0); in a fit
  it fails the fit, in ``compare`` the combination is a failed row;
- a value a law reads from its module (a lookup table, nested tuples, enums ...) is part of the
  kernel's fingerprint; a corrupt numba cache is recompiled, never the uncompiled fallback;
- printing from a law never reaches machine output on stdout; ``sys.exit`` and
  KeyboardInterrupt from a law are one error line; Ctrl-C and SIGTERM stop a compiled law that
  loops forever;
- the NaN message shows the state where the law returned it; numba's cache files go to the
  cache directory, never into the package.

The laws are in tests/adversarial_laws/mb_hostile_laws.py (one law for most cases, its
misbehaviour chosen by a parameter, so that its kernel is compiled once). CLI cases load it
through a real entry point (a ``.dist-info`` on PYTHONPATH).
"""
from __future__ import annotations

import enum
import importlib.util
import json
import math
import os
import re
import shutil
import signal
import subprocess
import sys
import textwrap
import time
import types
import warnings
from collections import namedtuple
from pathlib import Path

import numpy as np
import pytest

import musclebench as mb
from musclebench.comparison import compare
from musclebench.errors import SimulationError
from musclebench.fit.optimise import fit_problem
from musclebench.fit.problem import FitProblem
from musclebench.forward import FD_REL_STEP, ForwardModel, TrialSetup, model_free
from musclebench.kernel import KernelCompileWarning, kernel_for
from musclebench.kernel import compose
from musclebench.kernel.laws import fingerprint
from musclebench.model.combination import Combination
from musclebench.registry import build_registry
from musclebench.protocol import Protocol
from musclebench.simulate import simulate_ice

from conftest import ROOT, run_cli

PLUGIN_DIR = Path(__file__).resolve().parent / "adversarial_laws"
TIMES = np.round(np.arange(0.0, 1.5, 0.01), 12)
L_MTC = 0.0615


def _load_plugins():
    """Import the plugin module by file (its .dist-info on sys.path would register it in every
    later registry of this test process)."""
    name = "mb_hostile_laws"
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, PLUGIN_DIR / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod


hostile_laws = _load_plugins()


def _combination(activation):
    reg = mb.get_registry()
    return Combination(activation, reg.get("eccentric", "haeufle2014"),
                       reg.get("series", "haeufle2014"), presets=reg.presets)


HOSTILE = _combination(hostile_laws.Hostile())
QUITTER = _combination(hostile_laws.Quitter())


def _params(comb=HOSTILE, **values):
    return comb.parameters("piglet", {f"activation.{k}": v for k, v in values.items()})


def _outcome(comb, params, backend):
    """("ok", F_MTC) or ("error", message) of one ICE."""
    try:
        return "ok", simulate_ice(comb, params, L_MTC, times=TIMES, backend=backend).F_MTC
    except SimulationError as exc:
        return "error", str(exc)


@pytest.fixture(scope="module")
def hostile_kernel():
    """The hostile law's compiled kernel (compiled once; the CLI cases load it from the cache)."""
    k = kernel_for(HOSTILE)
    assert k.compiled, k.reason
    return k


@pytest.fixture(scope="module")
def cli_env():
    return {"PYTHONPATH": str(PLUGIN_DIR)}


def _cli(args, env, **kw):
    return run_cli(args, env_extra=env, timeout=kw.pop("timeout", 240), **kw)


SIM = ["simulate", "--l-mtc", str(L_MTC), "--dt", "0.01"]


# -- 1. a law's exception --------------------------------------------------------------------
def test_a_well_behaved_hostile_law_is_zajac(hostile_kernel):
    """mode 0: the plugin is Zajac's law, so the cases below differ only by the misbehaviour."""
    ref = _combination(mb.get_registry().get("activation", "zajac"))
    expected = simulate_ice(ref, ref.parameters("piglet"), L_MTC, times=TIMES).F_MTC
    got = simulate_ice(HOSTILE, _params(mode=0.0), L_MTC, times=TIMES).F_MTC
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-9)


@pytest.mark.parametrize("mode, words", [
    (1.0, ["ZeroDivisionError", "float division by zero"]),
    (2.0, ["RuntimeError", "hostile law: q above its threshold"]),
    (3.0, ["MemoryError", "hostile law: out of memory"]),
])
def test_a_raising_law_stops_the_ice_with_the_same_message(mode, words, hostile_kernel, capfd):
    """Compiled, the exception used to be printed ("Exception ignored in ...CPUContext") and
    the ICE went on with a 0 for the law's value: mode 1 kept q at 1 after t_off."""
    compiled = _outcome(HOSTILE, _params(mode=mode), "compiled")
    python = _outcome(HOSTILE, _params(mode=mode), "python")
    err = capfd.readouterr().err
    assert compiled[0] == "error", "the compiled kernel returned forces"
    assert compiled == python
    for w in words + ["activation sub-model 'hostile'", "Hostile.derivative",
                      "sub-model law code raised"]:
        assert w in compiled[1], (w, compiled[1])
    assert "Exception ignored" not in err and "Traceback" not in err, err


def test_a_raising_law_is_a_failed_row_in_compare(hostile_kernel, capfd):
    reg = build_registry(extra_plugins=[hostile_laws.Plugin()])
    ds = mb.load_dataset(mb.data.default_dataset_path()).subset(["h100"])
    ranking = compare(ds, activation=["zajac", "hostile"], eccentric=["haeufle2014"],
                      series=["haeufle2014"], registry=reg, fit=["ce.A_rel0"],
                      fix={"activation.mode": 1.0}, switching="fixed", starts=1, max_nfev=3,
                      jobs=1)
    rows = {r["combination"]: r for r in ranking.rows}
    bad = rows["hostile/haeufle2014/haeufle2014"]
    assert bad["status"] == "failed", bad
    for w in ["ZeroDivisionError", "Hostile.derivative", "activation sub-model 'hostile'",
              "third-party sub-models: activation 'hostile'"]:
        assert w in bad["message"], (w, bad["message"])
    assert rows["zajac/haeufle2014/haeufle2014"]["status"] == "ok"
    assert rows["zajac/haeufle2014/haeufle2014"]["rank"] == 1
    err = capfd.readouterr().err
    assert "Exception ignored" not in err, err[:2000]


def _tau_fit(**values):
    ds = mb.load_dataset(mb.data.default_dataset_path()).subset(["h100"])
    tau0 = _params().activation.tau
    fix = {f"activation.{k}": v for k, v in values.items()}
    fix["activation.above"] = tau0 * (1 + 1e-7)  # the start point is fine, its FD step is not
    problem = FitProblem(ds, HOSTILE, fit=["activation.tau"], fix=fix, switching="fixed")
    assert problem.x0[0] == tau0
    problem.residuals(problem.x0)  # simulable at the start point
    return fit_problem(problem, starts=1, max_nfev=5)


def test_a_law_raising_away_from_the_start_fails_the_fit(hostile_kernel):
    """Its finite-difference step used to become a zero Jacobian column, and the fit
    "converged" at the start point after one evaluation."""
    res = _tau_fit(mode=7.0)
    assert res.status == "failed", (res.status, res.start_stops, res.message)
    assert "RuntimeError: hostile law: tau above its threshold" in res.message
    assert "Hostile.derivative" in res.message


def test_a_nan_at_a_jacobian_step_is_no_zero_column(hostile_kernel):
    """A law's NaN at a finite-difference step used to leave a zero column; the step on the
    other side gives the derivative."""
    ds = mb.load_dataset(mb.data.default_dataset_path()).subset(["h100"])
    tau0 = _params().activation.tau
    problem = FitProblem(ds, HOSTILE, fit=["activation.tau"], switching="fixed",
                         fix={"activation.mode": 8.0, "activation.above": tau0 * (1 + 1e-7)})
    x = problem.x0
    r0 = problem.residuals(x)
    with pytest.raises(SimulationError, match="Hostile.derivative returned NaN"):
        problem.residuals(x * (1 + 1e-4))
    problem.jacobian_method = "fd"  # the fallback of a trial without sensitivities
    J = problem.jacobian(x, r0)
    h = FD_REL_STEP * x[0]
    expected = (r0 - problem.residuals(x - h)) / h
    assert np.max(np.abs(expected)) > 1.0
    np.testing.assert_allclose(J[:, 0], expected, rtol=0, atol=1e-6 * np.max(np.abs(expected)))
    # the exact Jacobian does not step at all; it agrees with that one-sided difference to
    # the difference's own truncation error
    problem.jacobian_method = "exact"
    np.testing.assert_allclose(problem.jacobian(x, r0)[:, 0], expected, rtol=0,
                               atol=5e-3 * np.max(np.abs(expected)))


class _Cliff(ForwardModel):
    """A forward model whose parameter vectors beyond ``edge`` cannot be simulated (as beyond
    an eccentric asymptote): the real forces elsewhere."""

    edge = math.inf
    infeasible = True

    def trial_forces(self, x, i, p=None, protocol=None):
        if x[0] > self.edge:
            err = SimulationError("beyond the cliff")
            err.infeasible = self.infeasible
            raise err
        return super().trial_forces(x, i, p, protocol)


def test_an_infeasible_step_is_differenced_on_the_other_side(hostile_kernel):
    """A forward step that cannot be simulated used to leave a zero column (the parameter
    seemed to have no effect); the step on the other side gives the derivative."""
    comb = mb.combination("zajac", "haeufle2014", "haeufle2014")
    base = comb.parameters("piglet")
    t = np.round(np.arange(0.0, 1.5, 0.01), 12)
    trial = TrialSetup("a", L_MTC, t, Protocol())
    fm = _Cliff(comb, base, [trial], model_free(comb, base, ["activation.tau"]))
    x = fm.x0
    f0 = fm.forces(x)
    h = 1e-4 * x[0]
    fm.edge = x[0]
    J = fm.jacobian(x, f0, steps=[h])
    xm = x.copy()
    xm[0] -= h
    expected = (f0[0] - fm.forces(xm)[0]) / h
    assert np.max(np.abs(expected)) > 1.0
    np.testing.assert_allclose(J[:, 0], expected, rtol=0, atol=1e-9)
    # on the edge itself (both steps infeasible; x is fine here only because f0 is given):
    # no derivative to take, and the optimiser cannot go there
    fm.edge = x[0] - 2 * h
    np.testing.assert_array_equal(fm.jacobian(x, f0, steps=[h]), 0.0)
    fm.infeasible = False  # a law's invalid value on both sides: the law's failure
    with pytest.raises(SimulationError, match="beyond the cliff"):
        fm.jacobian(x, f0, steps=[h])


# -- 2. stale kernels ------------------------------------------------------------------------
def _law_with(value, name="VALUE", extra=""):
    """A function reading the module-level ``name`` bound to ``value`` (same source each
    time)."""
    src = textwrap.dedent(f"""
        {extra}
        def law(x):
            return {name}
    """)
    mod = types.ModuleType("mb_fp_probe")
    mod.__dict__[name] = value
    exec(compile(src, "<mb_fp_probe>", "exec"), mod.__dict__)
    return mod.law


Pair = namedtuple("Pair", "a b")


class Colour(enum.Enum):
    RED = 1
    BLUE = 2


@pytest.mark.parametrize("a, b", [
    (np.array([1.0, 2.0]), np.array([1.0, 2.5])),
    (np.array([1.0, 2.0]), np.array([1.0, 2.0], dtype=np.float32)),
    (np.array([1.0, 2.0]), np.array([[1.0, 2.0]])),
    (((1.0, 2.0), 3.0), ((1.0, 2.5), 3.0)),
    (Pair(1.0, 2.0), Pair(1.0, 3.0)),
    (Colour.RED, Colour.BLUE),
    (np.float64(1.0), np.float64(2.0)),
])
def test_fingerprint_hashes_what_numba_freezes_by_value(a, b):
    """numba freezes module-level arrays, tuples (nested too), named tuples and enum members
    as compile-time constants: a kernel reused after one of them changed is stale."""
    assert fingerprint(_law_with(a)) != fingerprint(_law_with(b))
    assert fingerprint(_law_with(a)) == fingerprint(_law_with(np.copy(a) if isinstance(
        a, np.ndarray) else a))


def test_fingerprint_follows_module_attributes_closures_and_defaults():
    helpers = [types.ModuleType("mb_fp_helpers") for _ in range(2)]
    helpers[0].TABLE, helpers[1].TABLE = np.array([1.0]), np.array([2.0])
    src = "def law(x):\n    return h.TABLE[0] * x\n"
    fps = []
    for h in helpers:
        g = {"h": h}
        exec(src, g)
        fps.append(fingerprint(g["law"]))
    assert fps[0] != fps[1]
    # a helper reading another attribute of the same module
    helpers[1].TABLE = helpers[0].TABLE
    helpers[0].OTHER, helpers[1].OTHER = np.array([1.0]), np.array([3.0])
    src = ("def helper():\n    return h.OTHER[0]\n\n"
           "def law(x):\n    return h.TABLE[0] * helper() * x\n")
    fps = []
    for h in helpers:
        g = {"h": h}
        exec(src, g)
        fps.append(fingerprint(g["law"]))
    assert fps[0] != fps[1]

    def make(c):
        def law(x):
            return c[0] * x
        return law

    assert fingerprint(make(np.array([1.0]))) != fingerprint(make(np.array([2.0])))

    def with_default(value):
        g = {}
        exec("def law(x, t=None):\n    return t[0] * x\n", g)
        g["law"].__defaults__ = (value,)
        return g["law"]

    big = np.arange(2000.0)
    edited = big.copy()
    edited[1000] = -1.0  # repr() of a long array elides its middle
    assert fingerprint(with_default(big)) != fingerprint(with_default(edited))


TABLE_PLUGIN = '''
import numpy as np
from musclebench_plugins.activation.zajac import Zajac

TABLE = np.array([{rate}, 1.0])


class Tabled(Zajac):
    name = "tabled"

    @staticmethod
    def derivative(x, sigma, l_ce, ce, p):
        dq = x[0] - p.q0
        return (TABLE[0] * (sigma - sigma * (1.0 - p.beta) * dq - p.beta * dq) / p.tau,)
'''


def _tabled(tmp_path, rate):
    path = tmp_path / "mb_tabled.py"
    path.write_text(TABLE_PLUGIN.format(rate=rate))
    spec = importlib.util.spec_from_file_location("mb_tabled", path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules["mb_tabled"] = mod
    spec.loader.exec_module(mod)
    return _combination(mod.Tabled())


@pytest.mark.slow
def test_an_edited_lookup_table_is_never_stale(tmp_path):
    """Edit a module-level table the law reads (its source unchanged): the next kernel gives
    the edited forces (it used to reuse the old machine code, 1.67 N off)."""
    forces = []
    for rate in (1.0, 0.5):
        comb = _tabled(tmp_path, rate)
        p = comb.parameters("piglet")
        compiled = simulate_ice(comb, p, L_MTC, times=TIMES).F_MTC
        python = simulate_ice(comb, p, L_MTC, times=TIMES, backend="python").F_MTC
        assert kernel_for(comb).compiled
        np.testing.assert_allclose(compiled, python, rtol=0, atol=1e-9)
        forces.append(compiled)
    assert np.max(np.abs(forces[0] - forces[1])) > 0.5


def test_the_kernel_digest_does_not_depend_on_the_working_directory(tmp_path):
    """Run from the checkout (which holds musclebench.egg-info) every distribution was listed
    twice, so the same combination got another kernel, compiled once more."""
    code = ("import musclebench as mb; from musclebench.kernel import compose; "
            "print(compose.kernel_digest(mb.combination('zajac', 'haeufle2014', 'haeufle2014')))")
    digests = {subprocess.run([sys.executable, "-c", code], cwd=cwd, capture_output=True,
                              text=True, check=True).stdout.strip() for cwd in (ROOT, tmp_path)}
    assert len(digests) == 1, digests


@pytest.mark.slow
@pytest.mark.parametrize("damage", ["truncate", "random"])
def test_a_corrupt_kernel_cache_is_recompiled(damage, tmp_path, monkeypatch):
    """A truncated or overwritten numba cache file used to make the kernel run uncompiled
    (about 1000x slower) in every later process, with a warning blaming numba. A sub-model's
    compiled laws (the unit that is cached) are compiled again instead."""
    from musclebench.kernel import cache
    from musclebench.kernel import submodel as sm

    comb = mb.combination("zajac", "exponential", "constant-damping")
    p = comb.parameters("piglet")
    kernel_for(comb)  # compiled (or loaded) in this session's cache directory
    expected = simulate_ice(comb, p, L_MTC, times=TIMES).F_MTC
    w = sm.wrappers_for(comb.eccentric, True, cache.writable_dir("kernels"), print)
    kernels = tmp_path / "cache" / "kernels"
    kernels.mkdir(parents=True)
    for f in w.path.parent.glob(w.path.stem + ".*"):
        shutil.copy(f, kernels)
    shutil.copytree(cache.kernel_dir(w.path), kernels / w.path.stem)
    files = cache.files_in(kernels / w.path.stem)
    # index and data of each wrapper (a law's primal and tangent wrapper)
    assert len(files) == 2 * len(w.functions), files
    rng = np.random.default_rng(1)
    for f in files:
        size = f.stat().st_size
        f.write_bytes(f.read_bytes()[: size // 2] if damage == "truncate" else rng.bytes(size))
    monkeypatch.setenv("MUSCLEBENCH_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setattr(compose, "_kernels", {})
    monkeypatch.setattr(sm, "_compiled", {})
    with warnings.catch_warnings():
        warnings.simplefilter("error", KernelCompileWarning)
        again = kernel_for(comb)
        got = simulate_ice(comb, p, L_MTC, times=TIMES).F_MTC
    ecc = sm.wrappers_for(comb.eccentric, True, kernels, print)
    assert again.compiled and again.reason is None and ecc.path.parent == kernels
    assert len(cache.files_in(kernels / w.path.stem)) == len(files)
    np.testing.assert_array_equal(got, expected)


@pytest.mark.slow
def test_a_corrupt_integrator_cache_is_recompiled(tmp_path):
    """The integrator, compiled once for every combination, likewise (in a fresh process)."""
    from musclebench.kernel import cache, integrator

    kernel_for(mb.combination("zajac", "haeufle2014", "haeufle2014"))  # cached here
    copy = tmp_path / "cache"
    shutil.copytree(cache.cache_dir(), copy)
    d = copy / cache.module_dir(integrator.__file__).relative_to(cache.cache_dir())
    files = cache.files_in(d)
    assert any(f.name.startswith("integrator.simulate") for f in files), files
    for f in files:
        f.write_bytes(f.read_bytes()[: f.stat().st_size // 3])
    proc = run_cli(SIM + ["--activation", "zajac", "--format", "json"],
                   env_extra={"MUSCLEBENCH_CACHE_DIR": str(copy)}, timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "warning" not in proc.stderr, proc.stderr[-3000:]
    ref = _combination(mb.get_registry().get("activation", "zajac"))
    expected = simulate_ice(ref, ref.parameters("piglet"), L_MTC, dt=0.01).F_MTC
    np.testing.assert_allclose(json.loads(proc.stdout)["columns"]["F_MTC"], expected, rtol=0,
                               atol=1e-9)


# -- 6. output channels and signals ----------------------------------------------------------
@pytest.mark.parametrize("backend", ["compiled", "python"])
def test_a_printing_law_keeps_json_stdout_clean(backend, hostile_kernel, cli_env):
    proc = _cli(SIM + ["--activation", "hostile", "--set", "activation.mode=5", "--format",
                       "json", "--backend", backend], cli_env)
    assert proc.returncode == 0, proc.stderr[-2000:]
    doc = json.loads(proc.stdout)
    assert doc["combination"] == "hostile/haeufle2014/haeufle2014"
    assert "hostile law prints" in proc.stderr
    # the printing law is still Zajac's
    ref = _combination(mb.get_registry().get("activation", "zajac"))
    expected = simulate_ice(ref, ref.parameters("piglet"), L_MTC, dt=0.01).F_MTC
    np.testing.assert_allclose(doc["columns"]["F_MTC"], expected, rtol=0, atol=1e-9)


def test_a_law_writing_to_file_descriptor_1_keeps_csv_stdout_clean(cli_env):
    proc = _cli(SIM + ["--activation", "quitter", "--set", "activation.mode=4"], cli_env)
    assert proc.returncode == 0, proc.stderr[-2000:]
    lines = proc.stdout.splitlines()
    assert lines[0].startswith("time,F_MTC,") and len(lines) == 152, proc.stdout[:500]
    assert "quitter writes to fd 1" in proc.stderr


def test_a_printing_law_keeps_compare_json_clean(hostile_kernel, cli_env, tmp_path):
    ds = tmp_path / "ds"
    mb.data.write_dataset(mb.load_dataset(mb.data.default_dataset_path()).subset(["h100"]), ds)
    proc = _cli(["compare", str(ds), "--activation", "hostile", "--eccentric", "haeufle2014",
                 "--series", "haeufle2014", "--fit", "ce.A_rel0", "--fix",
                 "activation.mode=5", "--starts", "1", "--max-nfev", "2", "--jobs", "1",
                 "--switching", "fixed", "--format", "json"], cli_env)
    assert proc.returncode == 0, proc.stderr[-2000:]
    doc = json.loads(proc.stdout)
    assert doc["ranking"][0]["status"] == "ok"
    assert "hostile law prints" in proc.stderr


def _one_error_line(proc):
    errors = [ln for ln in proc.stderr.splitlines() if ln.startswith("musclebench: error:")]
    assert len(errors) == 1, proc.stderr
    assert "Traceback" not in proc.stderr, proc.stderr
    return errors[0]


@pytest.mark.parametrize("mode, what", [(1.0, "SystemExit"), (2.0, "KeyboardInterrupt")])
def test_sys_exit_or_keyboardinterrupt_from_a_law_is_one_error(mode, what, cli_env):
    proc = _cli(SIM + ["--activation", "quitter", "--set", f"activation.mode={mode}"], cli_env)
    assert proc.returncode == 2, (proc.returncode, proc.stderr)
    line = _one_error_line(proc)
    for w in [what, "Quitter.derivative", "activation sub-model 'quitter'"]:
        assert w in line, (w, line)
    assert proc.stdout == ""


def _stop_while_looping(args, env, marker, sig):
    proc = subprocess.Popen([sys.executable, "-m", "musclebench", *args], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env={**os.environ, **env})
    seen = []
    try:
        t0 = time.time()
        while time.time() - t0 < 240:
            line = proc.stdout.readline()
            if not line:
                break
            seen.append(line)
            if marker in line:
                break
        assert any(marker in s for s in seen), "".join(seen)
        time.sleep(0.5)  # well inside the loop
        proc.send_signal(sig)
        out, _ = proc.communicate(timeout=15)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    return proc.returncode, "".join(seen) + out


@pytest.mark.parametrize("sig, code, word", [(signal.SIGINT, 130, "interrupted"),
                                             (signal.SIGTERM, 143, "terminated")])
def test_a_signal_stops_a_compiled_law_that_loops(sig, code, word, hostile_kernel, cli_env):
    """Compiled code holds the GIL and never returns to Python's signal handler: only kill -9
    used to stop it."""
    rc, out = _stop_while_looping(SIM + ["--activation", "hostile", "--set",
                                         "activation.mode=6"], cli_env, "hostile law loops", sig)
    assert rc == code, out[-2000:]
    assert f"musclebench: {word}" in out and "Traceback" not in out, out[-2000:]


def test_ctrl_c_stops_an_uncompiled_law_and_is_no_error(cli_env):
    """The user's Ctrl-C inside law code is an interruption (130), not the law's error."""
    rc, out = _stop_while_looping(SIM + ["--activation", "quitter", "--set",
                                         "activation.mode=3"], cli_env, "quitter law sleeps",
                                  signal.SIGINT)
    assert rc == 130, out[-2000:]
    assert "musclebench: interrupted" in out and "error" not in out.replace(
        "KernelCompileWarning", ""), out[-2000:]


# -- 8. messages and where compiled code goes ------------------------------------------------
_WHERE = re.compile(r"at t = ([-\d.e+]+) s \(l_CE = ([-\d.e+]+) m, q = ([-\d.e+na]+)\)")


def test_the_nan_message_shows_the_state_that_produced_it(hostile_kernel):
    """The integrator reported the state at the start of the step, not the stage state where
    the law returned NaN (q below the law's threshold of 0.5)."""
    params = _params(mode=4.0, above=0.5)
    compiled = _outcome(HOSTILE, params, "compiled")
    python = _outcome(HOSTILE, params, "python")
    assert compiled[0] == "error" and compiled == python
    assert "returned NaN as the state derivative" in compiled[1], compiled[1]
    t, l_ce, q = (float(v) for v in _WHERE.search(compiled[1]).groups())
    assert q > 0.5, compiled[1]
    assert 0.1 < t < 1.1


def test_numba_caches_nothing_into_the_package(hostile_kernel):
    """An editable install used to get musclebench/kernel/__pycache__/*.nbi, *.nbc."""
    from musclebench.kernel import cache, integrator

    cache_root = cache.cache_dir().resolve()
    package = Path(mb.__file__).resolve().parent
    from musclebench.kernel import guard

    paths = [Path(integrator.simulate._cache.cache_path).resolve()]
    paths += [Path(f._cache.cache_path).resolve() for part in hostile_kernel.submodels
              for f in part.functions.values() if hasattr(f, "_cache")]
    paths += [Path(f._cache.cache_path).resolve() for f in guard._compile()]
    for p in paths:
        assert cache_root in p.parents, p
        assert package not in p.parents and p != package, p


@pytest.mark.slow
def test_a_read_only_install_compiles_into_the_cache_dir(tmp_path):
    """A copy of the package that cannot be written: the kernel is compiled into the cache
    directory, nothing is written into the package, no warning, the right forces."""
    from musclebench.kernel import cache, integrator

    site = tmp_path / "site"
    shutil.copytree(ROOT / "musclebench", site / "musclebench",
                    ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copytree(ROOT / "plugins" / "musclebench_plugins", site / "musclebench_plugins",
                    ignore=shutil.ignore_patterns("__pycache__"))
    cache_dir = tmp_path / "cache"
    # the integrator's cache (this session's; the copy's sources hash the same), so that only
    # the kernel is compiled in the fresh cache directory
    kernel_for(HOSTILE)
    d = cache.module_dir(integrator.__file__)
    shutil.copytree(d, cache_dir / "numba" / d.name)
    before = sorted(str(p.relative_to(site)) for p in site.rglob("*"))
    for p in [site, *site.rglob("*")]:
        p.chmod(p.stat().st_mode & ~0o222)
    try:
        proc = run_cli(SIM + ["--activation", "zajac", "--eccentric", "exponential", "--format",
                              "json"],
                       env_extra={"PYTHONPATH": str(site), "MUSCLEBENCH_CACHE_DIR": str(cache_dir),
                                  "PYTHONDONTWRITEBYTECODE": "1", "HOME": str(tmp_path / "home"),
                                  "XDG_CACHE_HOME": "", "NUMBA_CACHE_DIR": ""}, timeout=900)
        after = sorted(str(p.relative_to(site)) for p in site.rglob("*"))
    finally:
        for p in [site, *site.rglob("*")]:
            p.chmod(p.stat().st_mode | 0o200)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "warning" not in proc.stderr.lower(), proc.stderr[-3000:]
    assert f"cached in {cache_dir / 'kernels'}" in proc.stderr, proc.stderr[-3000:]
    assert after == before
    assert not (tmp_path / "home").exists()  # numba's own fallback, ~/.cache/numba: not used
    # the sub-models it needed, compiled into the cache directory: each one's generated module
    # beside numba's cache of its wrappers (a data file per wrapper)
    units = sorted(cache_dir.joinpath("kernels").glob("mbs_*.py"))
    assert units and all(cache.files_in(u.with_suffix("")) for u in units), units
    assert all(p.parent.with_suffix(".py") in units
               for p in (cache_dir / "kernels").rglob("*.nbc"))
    ref = mb.combination("zajac", "exponential", "haeufle2014")
    expected = simulate_ice(ref, ref.parameters("piglet"), L_MTC, dt=0.01).F_MTC
    np.testing.assert_allclose(json.loads(proc.stdout)["columns"]["F_MTC"], expected, rtol=0,
                               atol=1e-9)
