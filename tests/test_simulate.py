"""The ICE simulator against independent expectations.

- MODEL.md §8: F_MTC at 1.09 s and the peak CE velocities (reproduced to the printed precision);
- the LS-DYNA simulations of Kleinbach et al. (2017) after their time-stamp offset;
- the force equilibrium F_SEE + F_SDE − F_CE − F_PEE = 0 along trajectories, recomputed from the
  state columns by calling the plugins' laws directly in Python;
- the compiled kernel and the same source uncompiled agree to 1e-9 N for all 12 built-in
  combinations; switching times, irregular and single sample times; ill-posed states.
"""
from __future__ import annotations

import contextlib
import signal
import time

import numpy as np
import pytest

import musclebench as mb
from musclebench.errors import IllPosedStateError, ParameterError, ProtocolError
from musclebench.kernel import kernel_for
from musclebench.model.elements import f_isom, f_pee
from musclebench.simulate import Protocol, simulate_ice

from conftest import PIGLET_LENGTHS, PIGLET_TAGS, make, python_forces

fisom_v = np.vectorize(f_isom, excluded={1})
fpee_v = np.vectorize(f_pee, excluded={1})
ALL = [(a, e, s) for a in ("hatze", "zajac") for e in ("haeufle2014", "exponential")
       for s in ("haeufle2014", "constant-damping", "undamped")]


DAMPED = [(a, e, s) for a in ("hatze", "zajac") for e in ("haeufle2014", "exponential")
          for s in ("haeufle2014", "constant-damping")]
COMPARE_LENGTHS = (0.0541, 0.0664)
GRID = np.round(np.arange(1501) * 1e-3, 12)
FINE = np.round(np.arange(15001) * 1e-4, 12)

# MODEL.md §8 (Hatze: standard values; Zajac: Kleinbach et al.), haeufle2014 branches.
F_109 = {
    "hatze": (3.185, 6.638, 11.736, 17.445, 27.403, 29.344, 32.944, 38.291),
    "zajac": (3.525, 7.032, 12.154, 17.853, 27.683, 29.527, 33.002, 38.336),
}
PEAK_V = {  # % of v_max = 0.15 m/s: (shortening during [t_on, t_off), lengthening after t_off)
    "hatze": ((13.6, 7.4), (23.2, 9.8), (32.9, 12.6), (40.3, 15.4), (29.0, 20.0), (21.2, 21.0),
              (13.8, 11.9), (10.0, 9.9)),
    "zajac": ((23.5, 7.1), (35.0, 9.6), (42.7, 12.9), (45.8, 16.7), (21.8, 25.3), (14.6, 27.7),
              (8.4, 15.5), (5.7, 13.4)),
}


@pytest.fixture(scope="module")
def fine_runs():
    """Compiled runs of the Hatze and Zajac ICEs with haeufle2014 branches every 0.1 ms."""
    out = {}
    for act in ("hatze", "zajac"):
        comb, p = make(act, "haeufle2014", "haeufle2014")
        out[act] = [simulate_ice(comb, p, l, times=FINE) for l in PIGLET_LENGTHS]
    return out


_cache: dict = {}


def run(combo, l_mtc, backend):
    key = (combo, l_mtc, backend)
    if key not in _cache:
        comb, p = make(*combo)
        _cache[key] = simulate_ice(comb, p, l_mtc, times=GRID, backend=backend)
    return _cache[key]


# -- MODEL.md §8 ------------------------------------------------------------------------------
@pytest.mark.parametrize("act", ["hatze", "zajac"])
def test_force_at_1_09_s(fine_runs, act):
    i = int(np.nonzero(FINE == 1.09)[0][0])
    got = [round(float(r.F_MTC[i]), 3) for r in fine_runs[act]]
    assert got == list(F_109[act])


@pytest.mark.parametrize("act", ["hatze", "zajac"])
def test_force_at_1_09_s_single_sample(act):
    comb, p = make(act, "haeufle2014", "haeufle2014")
    got = [round(float(simulate_ice(comb, p, l, times=[1.09]).F_MTC[0]), 3)
           for l in PIGLET_LENGTHS]
    assert got == list(F_109[act])


@pytest.mark.parametrize("act", ["hatze", "zajac"])
def test_peak_ce_velocities(fine_runs, act):
    on = (FINE >= 0.1) & (FINE < 1.1)
    off = FINE >= 1.1
    got = []
    for r in fine_runs[act]:
        short = -r.v_CE[on].min() / 0.15 * 100
        lengthen = r.v_CE[off].max() / 0.15 * 100
        got.append((round(float(short), 1), round(float(lengthen), 1)))
    assert got == list(PEAK_V[act])


# -- Kleinbach et al. (2017) LS-DYNA simulations ----------------------------------------------
@pytest.mark.parametrize("act", ["hatze", "zajac"])
def test_kleinbach_lsdyna(fine_runs, kleinbach_dir, act):
    report = []
    for r, tag in zip(fine_runs[act], PIGLET_TAGS):
        path = kleinbach_dir / f"isometric_piglet_{act}_h{tag}_force.dat"
        data = np.loadtxt(path, skiprows=1)
        t, f = data[:, 0], data[:, 1]
        best = (np.inf, None)
        for shift in np.arange(0.0, 8.0 + 1e-9, 0.1) * 1e-3:
            ts = t + shift  # their stamp t is our time t + shift
            m = (ts >= 0) & (ts <= 1.5)
            rms = float(np.sqrt(np.mean((np.interp(ts[m], FINE, r.F_MTC) - f[m]) ** 2)))
            if rms < best[0]:
                best = (rms, shift)
        report.append((tag, best[1] * 1e3, best[0]))
    for tag, shift_ms, rms in report:
        assert 2.0 <= shift_ms <= 6.0, (tag, shift_ms, rms)
        assert rms <= 0.1, (tag, shift_ms, rms)


# -- force equilibrium along trajectories -----------------------------------------------------
@pytest.mark.parametrize("backend", ["compiled", "python"])
@pytest.mark.parametrize("combo", DAMPED, ids=["/".join(c) for c in DAMPED])
def test_force_equilibrium_along_trajectory(combo, backend):
    comb, p = make(*combo)
    l_mtc = COMPARE_LENGTHS[0]
    r = run(combo, l_mtc, backend)
    assert np.all(np.isfinite(r.F_MTC))
    # the reported columns balance
    resid = r.F_SEE + r.F_SDE - r.F_CE - r.F_PEE
    assert np.max(np.abs(resid)) < 1e-9 * p.ce.F_max
    # and so do forces recomputed from the state (ℓ_CE, v_CE, q) with the Python laws
    for i in range(0, GRID.size, 7):
        l, v, q = float(r.l_CE[i]), float(r.v_CE[i]), float(r.q[i])
        fce, fpee, fsee, fsde = python_forces(comb, p, l, v, q, l_mtc)
        assert fsee + fsde - fce - fpee == pytest.approx(0.0, abs=1e-8 * p.ce.F_max)
        assert r.F_MTC[i] == pytest.approx(fsee + fsde, abs=1e-9)


@pytest.mark.parametrize("combo", ALL, ids=["/".join(c) for c in ALL])
def test_compiled_and_uncompiled_agree(combo):
    """The same kernel source, compiled by numba and run as plain Python, gives the same ICE
    (to round-off: both take the same steps), stiff undamped combinations included."""
    a = run(combo, COMPARE_LENGTHS[1], "compiled")
    b = run(combo, COMPARE_LENGTHS[1], "python")
    assert a.n_steps == b.n_steps
    assert np.max(np.abs(a.F_MTC - b.F_MTC)) <= 1e-9
    assert np.max(np.abs(a.l_CE - b.l_CE)) <= 1e-12


@pytest.mark.parametrize("combo", ALL, ids=["/".join(c) for c in ALL])
def test_every_builtin_kernel_is_compiled(combo):
    comb, _ = make(*combo)
    k = kernel_for(comb)
    assert k.compiled and k.reason is None


def test_rest_is_static_equilibrium():
    """Before t_on the MTC rests: F_SEE = F_max q0 F_isom + F_PEE, v = 0."""
    comb, p = make("zajac", "haeufle2014", "haeufle2014")
    r = simulate_ice(comb, p, 0.0615, times=[0.0, 0.05, 0.0999])
    iso = p.ce.F_max * 1e-4 * fisom_v(r.l_CE, p.ce) + fpee_v(r.l_CE, p.ce)
    np.testing.assert_allclose(r.F_SEE, iso, rtol=1e-9)
    np.testing.assert_allclose(r.v_CE, 0.0, atol=1e-12)
    assert np.ptp(r.F_MTC) < 1e-9


def test_force_rises_and_falls():
    comb, p = make("hatze", "haeufle2014", "haeufle2014")
    r = run(("hatze", "haeufle2014", "haeufle2014"), 0.0541, "compiled")
    rest, peak, end = r.F_MTC[50], r.F_MTC[1099], r.F_MTC[-1]
    assert peak > 3 * rest and end < 0.2 * peak
    assert np.all(np.diff(r.F_MTC[100:400]) > -1e-9)  # rising after t_on


# -- sample times and switching times ---------------------------------------------------------
@pytest.mark.parametrize("backend", ["compiled", "python"])
def test_irregular_and_single_sample_times(backend):
    comb, p = make("zajac", "exponential", "haeufle2014")
    rng = np.random.default_rng(3)
    times = np.unique(np.concatenate([[0.0, 0.1, 1.1, 1.5], rng.uniform(0, 1.5, 37)]))
    r = simulate_ice(comb, p, 0.0578, times=times, backend=backend)
    assert r.time.shape == times.shape and np.all(np.isfinite(r.F_MTC))
    for i in ((0, 5, 17, times.size - 1) if backend == "compiled" else (17, times.size - 1)):
        one = simulate_ice(comb, p, 0.0578, times=[times[i]], backend=backend)
        assert one.F_MTC.shape == (1,)
        assert one.F_MTC[0] == pytest.approx(r.F_MTC[i], abs=1e-9)


@pytest.mark.parametrize("backend", ["compiled", "python"])
def test_switches_off_grid_same_values_as_dense_grid(backend):
    comb, p = make("hatze", "haeufle2014", "haeufle2014")
    proto = Protocol(t_on=0.10037, t_off=1.10071, t_end=1.5)
    coarse = np.round(np.arange(151) * 0.01, 12)
    dense = np.round(np.arange(15001) * 1e-4, 12) if backend == "compiled" else \
        np.round(np.arange(3001) * 5e-4, 12)
    a = simulate_ice(comb, p, 0.0615, proto, times=coarse, backend=backend)
    b = simulate_ice(comb, p, 0.0615, proto, times=dense, backend=backend)
    idx = np.searchsorted(dense, coarse)
    assert np.allclose(dense[idx], coarse)
    assert np.max(np.abs(a.F_MTC - b.F_MTC[idx])) < 1e-9


@pytest.mark.parametrize("backend", ["compiled", "python"])
def test_integration_honours_switching_times(backend):
    """Shifting t_on and t_off by δ (off every sample grid) shifts the response by δ exactly.

    Before t_on the muscle rests in its static equilibrium, so the response depends on t − t_on
    only; an integrator stepping across a switch would break this by far more than 1e-5 N."""
    comb, p = make("hatze", "haeufle2014", "haeufle2014")
    delta = 3.7e-4
    base = np.round(np.arange(0, 1.4, 2.5e-3), 12)
    a = simulate_ice(comb, p, 0.0578, Protocol(0.1, 1.1, 1.5), times=base, backend=backend)
    b = simulate_ice(comb, p, 0.0578, Protocol(0.1 + delta, 1.1 + delta, 1.5),
                     times=base + delta, backend=backend)
    assert np.max(np.abs(a.F_MTC - b.F_MTC)) < 1e-5


def test_backends_agree_on_switch_off_grid():
    comb, p = make("zajac", "haeufle2014", "constant-damping")
    proto = Protocol(t_on=0.0503, t_off=0.7007, t_end=1.0)
    times = np.round(np.arange(0, 1.0, 0.0031), 12)
    a = simulate_ice(comb, p, 0.0633, proto, times=times, backend="compiled")
    b = simulate_ice(comb, p, 0.0633, proto, times=times, backend="python")
    assert np.max(np.abs(a.F_MTC - b.F_MTC)) < 1e-4


# -- the undamped series element -------------------------------------------------------------
class Hang(Exception):
    pass


@contextlib.contextmanager
def deadline(seconds: int):
    """Fail instead of hanging: SIGALRM interrupts Python code (the Python backend) after
    ``seconds``; the compiled kernel has its own step budget."""
    if not hasattr(signal, "SIGALRM"):
        yield
        return

    def handler(signum, frame):
        raise Hang(f"simulation did not finish within {seconds} s")

    old = signal.signal(signal.SIGALRM, handler)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


ILL_POSED_SET = {"ce.F_PEE": 0.0, "ce.dW_des": 0.1}


@pytest.mark.parametrize("backend", ["compiled", "python"])
def test_ill_posed_undamped_raises_with_time_and_state(backend):
    """Without PEE and with a steep descending limb, the undamped hyperbola has no finite
    velocity at long lengths (MODEL.md §5): a clear error, quickly, never NaN or a hang."""
    comb = mb.combination("hatze", "haeufle2014", "undamped")
    p = comb.parameters("piglet", ILL_POSED_SET)
    t0 = time.perf_counter()
    with pytest.raises(IllPosedStateError) as info, deadline(30):
        simulate_ice(comb, p, 0.0677, backend=backend)
    assert time.perf_counter() - t0 < 10.0
    err = info.value
    msg = str(err)
    assert "t = " in msg and "l_CE = " in msg and "q = " in msg and "undamped" in msg
    assert 0.0 <= err.time <= 1.5
    assert 0.0 < err.l_ce < 0.0677 and 0.0 < err.q <= 1.0


def test_ill_posed_cli_exits_cleanly_without_hanging():
    """In a subprocess with a timeout, so that a hang fails the test instead of blocking it:
    ``musclebench simulate`` on both backends exits 2 with one message and no traceback."""
    sets = [f"{k}={v}" for k, v in ILL_POSED_SET.items()]
    script = (
        "import sys\n"
        "from musclebench.cli import main\n"
        "for backend in ('compiled', 'python'):\n"
        "    args = ['simulate', '--series', 'undamped', '--l-mtc', '0.0677', '--backend', backend]\n"
        f"    for s in {sets!r}:\n"
        "        args += ['--set', s]\n"
        "    print('rc', backend, main(args), file=sys.stderr)\n"
    )
    import subprocess
    import sys

    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          timeout=60)
    err = proc.stderr
    assert proc.returncode == 0 and "Traceback" not in err, err
    assert "rc compiled 2" in err and "rc python 2" in err
    assert err.count("musclebench: error:") == 2
    assert err.count("ill-posed") == 2 and "t = " in err and "l_CE = " in err


@pytest.mark.parametrize("l_mtc", [0.0523, 0.0664, 0.0677])
def test_undamped_hyperbola_standard_piglet_is_well_posed(l_mtc):
    """At the standard piglet values the undamped hyperbola stays below its eccentric asymptote:
    the lengthening speed grows like 1/(distance to the asymptote), which keeps the state away
    from it. Both backends agree with each other and with the damped model at 1.09 s."""
    comb, p = make("hatze", "haeufle2014", "undamped")
    a = simulate_ice(comb, p, l_mtc, times=GRID, backend="compiled")
    b = simulate_ice(comb, p, l_mtc, times=GRID, backend="python")
    assert np.max(np.abs(a.F_MTC - b.F_MTC)) < 1e-4
    margin = p.eccentric.F_e * p.ce.F_max * a.q * fisom_v(a.l_CE, p.ce) - (a.F_SEE - a.F_PEE)
    assert margin.min() > 0
    i = PIGLET_LENGTHS.index(l_mtc)
    assert round(float(a.F_MTC[1090]), 3) == F_109["hatze"][i]


def test_python_backend_retries_rejected_stages():
    """A trial stage of the integrator beyond the asymptote is a rejected step, not an ill-posed
    trajectory. The compiled kernel shrinks the step and goes on; the Python path must agree."""
    comb, p = make("hatze", "haeufle2014", "undamped", ce__F_PEE=0.5)
    a = simulate_ice(comb, p, 0.0677, times=GRID, backend="compiled")
    margin = p.eccentric.F_e * p.ce.F_max * a.q * fisom_v(a.l_CE, p.ce) - (a.F_SEE - a.F_PEE)
    assert margin.min() > 0  # the compiled trajectory is valid throughout
    b = simulate_ice(comb, p, 0.0677, times=GRID, backend="python")
    assert np.max(np.abs(a.F_MTC - b.F_MTC)) < 1e-4


# -- bad input --------------------------------------------------------------------------------
@pytest.mark.parametrize("values, words", [
    ({"activation.m": -1.0}, ["activation.m", "-1", "lower bound 0.5", "1/s"]),
    ({"eccentric.F_e": 5.0}, ["eccentric.F_e", "5", "upper bound 3"]),
    ({"activation.m": "abc"}, ["activation.m", "'abc'"]),
    ({"activation.foo": 1.0}, ["activation.foo", "unknown"]),
    ({"m": 1.0}, ["'m'", "unknown"]),
    ({"ce.F_max": float("nan")}, ["ce.F_max", "nan"]),
])
def test_bad_parameters_api(values, words):
    comb = mb.combination("hatze", "haeufle2014", "haeufle2014")
    with pytest.raises(ParameterError) as info:
        comb.parameters("piglet", values)
    for w in words:
        assert w in str(info.value), (w, str(info.value))


@pytest.mark.parametrize("kwargs, words", [
    (dict(t_on=0.5, t_off=0.2), ["t_off", "0.2", "t_on", "0.5"]),
    (dict(t_on=-0.1), ["t_on", "-0.1", "negative"]),
    (dict(t_end=1.0), ["t_end", "1.0", "t_off"]),
    (dict(t_on=float("nan")), ["t_on", "nan"]),
])
def test_impossible_protocol(kwargs, words):
    with pytest.raises(ProtocolError) as info:
        Protocol(**kwargs)
    for w in words:
        assert w in str(info.value)


@pytest.mark.parametrize("times, words", [
    ([0.0, 0.2, 0.2, 0.3], ["increase", "0.2"]),
    ([0.0, 0.3, 0.2], ["increase", "0.2", "0.3"]),
    ([-0.1, 0.2], ["negative", "-0.1"]),
    ([0.0, 2.0], ["2.0", "t_end"]),
    ([], ["non-empty"]),
    ([0.0, float("nan")], ["NaN"]),
])
def test_bad_sample_times(times, words):
    comb, p = make("zajac", "haeufle2014", "haeufle2014")
    with pytest.raises(ProtocolError) as info:
        simulate_ice(comb, p, 0.06, times=times)
    for w in words:
        assert w in str(info.value)


@pytest.mark.parametrize("l_mtc, words", [
    (0.044, ["l_MTC", "0.044", "slack", "0.045"]),
    (0.045, ["l_MTC", "0.045", "slack"]),
    (-1.0, ["l_MTC", "-1"]),
])
def test_mtc_length_below_slack(l_mtc, words):
    comb, p = make("zajac", "haeufle2014", "haeufle2014")
    with pytest.raises(ProtocolError) as info:
        simulate_ice(comb, p, l_mtc)
    for w in words:
        assert w in str(info.value)


def test_bad_dt():
    comb, p = make("zajac", "haeufle2014", "haeufle2014")
    for dt in (0.0, -1e-3):
        with pytest.raises(ProtocolError, match="dt"):
            simulate_ice(comb, p, 0.06, dt=dt)
