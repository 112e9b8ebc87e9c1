#!/usr/bin/env python
"""Speed and accuracy benchmark of ``musclebench.simulate_ice`` (issue 2 targets).

Run from the repository root::

    python benchmarks/bench_simulate.py            # full run (several minutes on 2 cores)
    python benchmarks/bench_simulate.py --quick    # fewer repeats, smaller calibration ladder
    python benchmarks/bench_simulate.py --json out.json

What is measured (see benchmarks/README.md for the meaning of every column):

1. per built-in combination, one piglet ICE (ℓ_MTC 61.5 mm, σ = 1 on [0.1, 1.1) s, t_end 1.5 s,
   output every 1 ms): median wall time of ``simulate_ice`` (compiled path, warm) and of the raw
   kernel call; max |ΔF_MTC| over the eight MODEL.md lengths against (a) the same kernel at
   rtol 1e-12 with matching tiny atol and (b) the independent baseline at rtol 1e-11.
2. the independent ``solve_ivp`` baseline (benchmarks/_baseline_solve_ivp.py) at an rtol chosen so
   that its error matches musclebench's; speed ratio and the cross-check baseline vs musclebench.
3. the plain-Python plugin path (``backend="python"``) and its slowdown.
4. OpenSim Thelen2003Muscle / Millard2012EquilibriumMuscle ICE (optional, if ``opensim`` imports).
5. cold start of a fresh interpreter (empty numba cache, then warm cache) and of the CLI.
"""
from __future__ import annotations

import argparse
import datetime as _dt
import gc
import inspect
import json
import math
import os
import platform
import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))

import _baseline_solve_ivp as bl  # noqa: E402

import musclebench as mb  # noqa: E402
from musclebench import kernels  # noqa: E402
from musclebench import simulate as msim  # noqa: E402
from musclebench.errors import IllPosedStateError, MusclebenchError  # noqa: E402

TARGET_MS = 0.3          # median wall time per ICE [ms]
TARGET_DF = 1e-4         # max |ΔF_MTC| [N]
TARGET_RATIO = 20.0      # speed-up over the solve_ivp baseline
L_TIMED = 0.0615         # ℓ_MTC of the timed ICE [m]
LENGTHS = bl.LENGTHS     # the eight MODEL.md lengths [m]
PROTOCOL = msim.Protocol(0.1, 1.1, 1.5)
TIMES = PROTOCOL.times(1e-3)
REF_RTOL_KERNEL = 1e-12
REF_RTOL_BASELINE = 1e-11
REF_MAX_STEPS = 3_000_000


# ----------------------------------------------------------------------------------------------
# helpers
# ----------------------------------------------------------------------------------------------
class _Timeout(Exception):
    pass


def _alarm(seconds: float):
    """Context manager raising _Timeout after ``seconds`` (main thread, Unix)."""
    class _Ctx:
        def __enter__(self):
            def handler(signum, frame):
                raise _Timeout()
            self.old = signal.signal(signal.SIGALRM, handler)
            signal.setitimer(signal.ITIMER_REAL, seconds)

        def __exit__(self, *exc):
            signal.setitimer(signal.ITIMER_REAL, 0)
            signal.signal(signal.SIGALRM, self.old)
            return False
    return _Ctx()


MIN_TIMES: list[float] = []


def median_time(fn, repeats: int, budget_s: float, min_repeats: int = 3) -> tuple[float, int]:
    """Median wall time [s] of ``fn()`` over up to ``repeats`` calls within ``budget_s``
    (the minimum is left in MIN_TIMES[-1])."""
    ts = []
    gc_was = gc.isenabled()
    gc.disable()
    try:
        t_start = time.perf_counter()
        while len(ts) < repeats:
            t0 = time.perf_counter()
            fn()
            ts.append(time.perf_counter() - t0)
            if len(ts) >= min_repeats and time.perf_counter() - t_start > budget_s:
                break
    finally:
        if gc_was:
            gc.enable()
    MIN_TIMES.append(min(ts))
    return statistics.median(ts), len(ts)


def fmt_ms(s: float | None) -> str:
    if s is None or not math.isfinite(s):
        return "-"
    ms = s * 1e3
    return f"{ms:.3f}" if ms < 10 else f"{ms:.1f}" if ms < 1000 else f"{ms:.0f}"


def fmt_e(x: float | None) -> str:
    return "-" if x is None or not math.isfinite(x) else f"{x:.1e}"


def baseline_params_from(params) -> dict[str, float]:
    """Check that musclebench's piglet preset equals the MODEL.md card of the baseline."""
    flat = params.flat()
    act = params.combination.activation.name
    mapping = {}
    for k, v in flat.items():
        g, n = k.split(".", 1)
        if g == "activation":
            n = f"{act}_{n}"
        mapping[n] = v
    diffs = {k: (mapping[k], bl.PIGLET[k]) for k in mapping
             if k in bl.PIGLET and not math.isclose(mapping[k], bl.PIGLET[k], rel_tol=1e-12)}
    return diffs


class Kernel:
    """Direct call of the compiled kernel, arguments built by parameter name (robust to
    signature additions such as ``max_steps``)."""

    def __init__(self, comb, params, l_mtc, rtol=msim.RTOL, atol_l=None, atol_x=None,
                 max_steps=None, force_only=False):
        c, a, e, s = msim.kernel_arrays(params)
        self.out = np.empty((len(kernels.ROWS), TIMES.size))
        values = dict(
            ak=comb.activation.kernel, ek=comb.eccentric.kernel, sk=comb.series.kernel,
            c=c, a=a, e=e, s=s, lmtc=float(l_mtc), t_on=PROTOCOL.t_on, t_off=PROTOCOL.t_off,
            t_end=PROTOCOL.t_end, times=TIMES, rtol=rtol,
            atol_l=msim.ATOL_L if atol_l is None else atol_l,
            atol_x=msim.ATOL_X if atol_x is None else atol_x,
            max_steps=getattr(msim, "MAX_STEPS", 200_000) if max_steps is None else max_steps,
            out=self.out,
        )
        if force_only:
            values["force_only"] = True
        args = []
        for name, prm in inspect.signature(kernels.simulate_kernel.py_func).parameters.items():
            if name in values:
                args.append(values[name])
            elif prm.default is not inspect.Parameter.empty:
                break
            else:
                raise TypeError(f"kernels.simulate_kernel: unknown argument {name!r}")
        self.args = tuple(args)

    def __call__(self):
        return kernels.simulate_kernel(*self.args)

    def run(self):
        r = self()
        status, n_steps = int(r[0]), int(r[-1])
        return status, r, n_steps, self.out[0].copy()


HAS_FORCE_ONLY = "force_only" in inspect.signature(kernels.simulate_kernel.py_func).parameters


def status_name(code: int) -> str:
    for n in ("OK", "ILL_POSED", "NO_EQUILIBRIUM", "STEP_FAILURE", "STEP_BUDGET"):
        if getattr(kernels, n, None) == code:
            return n
    return str(code)


# ----------------------------------------------------------------------------------------------
# 1-3: musclebench vs references vs baseline vs python path
# ----------------------------------------------------------------------------------------------
def run_ice(comb, params, L, **kw):
    """simulate_ice → (F or None, steps, message)."""
    try:
        r = msim.simulate_ice(comb, params, L, PROTOCOL, dt=1e-3, **kw)
        return r.F_MTC, r.n_steps, "ok"
    except IllPosedStateError as exc:
        return None, 0, f"ill-posed: {str(exc).split(':')[1].strip()[:60]}"
    except MusclebenchError as exc:
        import re
        m = re.search(r"more than (\d+) integrator steps by t = ([0-9.eE+-]+) s", str(exc))
        if m:
            return None, 0, f"step budget {m.group(1)} exceeded at t = {m.group(2)} s"
        return None, 0, f"{type(exc).__name__}: {exc}"[:100]


def kernel_reference(comb, params, L):
    lopt = params.ce.l_opt
    k = Kernel(comb, params, L, rtol=REF_RTOL_KERNEL, atol_l=0.1 * REF_RTOL_KERNEL * lopt,
               atol_x=0.1 * REF_RTOL_KERNEL, max_steps=REF_MAX_STEPS)
    status, r, n, F = k.run()
    if status != kernels.OK:
        return None, n, f"{status_name(status)} at t = {float(r[1]):.4g} s"
    return F, n, "ok"


def baseline_model(comb) -> bl.BaselineModel:
    return bl.BaselineModel(*comb.key)


def baseline_method(comb, reference=False) -> str:
    """RK45 (the solve_ivp default) for damped models; DOP853 for their tight reference.
    Undamped models are stiff: LSODA (then Radau if LSODA lands beyond the asymptote)."""
    undamped = comb.series.name == "undamped"
    if undamped:
        return "Radau" if reference else "LSODA"
    return "DOP853" if reference else "RK45"


def baseline_run(model, L, rtol, method, max_rhs=2_000_000, timeout=None):
    try:
        if timeout:
            with _alarm(timeout):
                r = model.simulate(L, TIMES, rtol=rtol, method=method, max_rhs=max_rhs)
        else:
            r = model.simulate(L, TIMES, rtol=rtol, method=method, max_rhs=max_rhs)
        return r["F_MTC"], r["n_steps"], "ok"
    except bl.BaselineIllPosed as exc:
        return None, 0, f"ill-posed at t = {exc.t:.4g} s"
    except bl.BaselineBudget as exc:
        return None, 0, f"budget: {exc}"
    except _Timeout:
        return None, 0, f"timeout ({timeout:.0f} s)"


def maxdiff(a: dict, b: dict) -> float | None:
    ds = [float(np.max(np.abs(a[L] - b[L]))) for L in a if a[L] is not None and b.get(L) is not None]
    return max(ds) if ds else None


def bench_combination(comb, opts, log) -> dict:
    params = comb.parameters("piglet")
    res: dict = dict(name=comb.name, undamped=comb.series.name == "undamped")
    res["preset_vs_model_md"] = {k: list(v) for k, v in baseline_params_from(params).items()}
    lengths = LENGTHS

    # -- musclebench at default tolerance, all lengths
    mbF, mbsteps, mbmsg, mbtime = {}, {}, {}, {}
    for L in lengths:
        t0 = time.perf_counter()
        mbF[L], mbsteps[L], mbmsg[L] = run_ice(comb, params, L)
        mbtime[L] = time.perf_counter() - t0  # one warm call
    # -- tight kernel reference
    kref, krefsteps, krefmsg = {}, {}, {}
    for L in lengths:
        kref[L], krefsteps[L], krefmsg[L] = kernel_reference(comb, params, L)
    # -- independent tight baseline reference
    model = baseline_model(comb)
    bref, brefmsg = {}, {}
    rmeth = baseline_method(comb, reference=True)
    for L in lengths:
        bref[L], _, brefmsg[L] = baseline_run(model, L, REF_RTOL_BASELINE, rmeth,
                                             timeout=opts.ref_timeout)
    res["per_length"] = {
        f"{L * 1e3:.1f}": dict(musclebench=mbmsg[L], steps=mbsteps[L], seconds=mbtime[L],
                               kernel_ref=krefmsg[L], kernel_ref_steps=krefsteps[L],
                               baseline_ref=brefmsg[L],
                               F_1090=None if mbF[L] is None else float(mbF[L][1090]))
        for L in lengths}
    res["err_vs_kernel_ref"] = maxdiff(mbF, kref)
    res["err_vs_baseline_ref"] = maxdiff(mbF, bref)
    res["refs_agree"] = maxdiff(kref, bref)  # kernel@1e-12 vs baseline@1e-11
    res["n_ok_lengths"] = sum(mbF[L] is not None for L in lengths)

    # -- timing at 61.5 mm (compiled, warm)
    F, steps, msg = run_ice(comb, params, L_TIMED)
    res["steps_61_5"] = steps
    res["status_61_5"] = msg
    if F is not None:
        budget = opts.budget * (0.3 if res["undamped"] else 1.0)
        res["t_simulate"], res["n_rep"] = median_time(
            lambda: msim.simulate_ice(comb, params, L_TIMED, PROTOCOL, dt=1e-3),
            opts.repeats, budget)
        res["t_simulate_min"] = MIN_TIMES[-1]
        k = Kernel(comb, params, L_TIMED)
        res["t_kernel"], _ = median_time(k, opts.repeats, budget)
        res["t_kernel_min"] = MIN_TIMES[-1]
        if HAS_FORCE_ONLY:  # F_MTC-only kernel mode (dense v_CE, no equilibrium per sample)
            k = Kernel(comb, params, L_TIMED, force_only=True)
            res["t_kernel_fonly"], _ = median_time(k, opts.repeats, budget)
            errs = []
            for L in lengths:
                if kref[L] is not None:
                    st, _r, _n, Fo = Kernel(comb, params, L, force_only=True).run()
                    errs.append(float(np.max(np.abs(Fo - kref[L]))) if st == kernels.OK else math.inf)
            res["err_fonly_vs_kernel_ref"] = max(errs) if errs else None
    else:
        res["t_simulate"] = res["t_kernel"] = None

    # -- baseline: calibrate rtol to musclebench's error, then time it at 61.5 mm
    ref = kref if res["err_vs_kernel_ref"] is not None else bref
    target_err = res["err_vs_kernel_ref"]
    meth = baseline_method(comb)
    ladder = opts.ladder_undamped if res["undamped"] else opts.ladder
    cal = []
    if target_err is not None:
        methods = (meth, "Radau") if res["undamped"] else (meth,)
        for rtol in ladder:
            for mth in methods:
                bF = {}
                msgs = []
                t0 = time.perf_counter()
                for L in lengths:
                    if ref.get(L) is None:
                        bF[L] = None
                        continue
                    bF[L], _, m = baseline_run(model, L, rtol, mth, timeout=opts.ref_timeout)
                    if m != "ok":
                        msgs.append(f"{L * 1e3:.1f}: {m}")
                err = maxdiff(bF, ref)
                cal.append(dict(rtol=rtol, method=mth, err=err, failures=msgs,
                                seconds=time.perf_counter() - t0, F=bF))
                if not msgs:
                    break
            if err is not None and not msgs and err <= target_err:
                break  # ladder runs loose → tight: first one at least as accurate
        usable = [c for c in cal if c["err"] is not None and not c["failures"]]
        if usable:
            # closest error to musclebench's (log scale)
            best = min(usable, key=lambda c: abs(math.log(max(c["err"], 1e-300) / max(target_err, 1e-300))))
            res["baseline_rtol"] = best["rtol"]
            res["baseline_method"] = meth = best["method"]
            res["baseline_err"] = best["err"]
            res["baseline_vs_musclebench"] = maxdiff(best["F"], mbF)
            bF1, bsteps, bmsg = baseline_run(model, L_TIMED, best["rtol"], meth)
            res["baseline_steps_61_5"] = bsteps
            if bF1 is not None:
                res["t_baseline"], _ = median_time(
                    lambda: model.simulate(L_TIMED, TIMES, rtol=best["rtol"], method=meth),
                    opts.baseline_repeats, opts.budget)
    res["baseline_calibration"] = [{k: v for k, v in c.items() if k != "F"} for c in cal]
    if res.get("t_baseline") and res.get("t_simulate"):
        res["ratio"] = res["t_baseline"] / res["t_simulate"]

    # -- plain-Python plugin path
    if F is not None and not (opts.quick and res["undamped"]):
        try:
            with _alarm(opts.python_timeout):
                t0 = time.perf_counter()
                pF, psteps, pmsg = run_ice(comb, params, L_TIMED, backend="python")
                t1 = time.perf_counter() - t0
            res["python_steps"] = psteps
            res["python_status"] = pmsg
            if pF is not None:
                res["python_err_vs_ref"] = (None if kref.get(L_TIMED) is None
                                            else float(np.max(np.abs(pF - kref[L_TIMED]))))
                if t1 * opts.python_repeats < opts.python_timeout:
                    with _alarm(opts.python_timeout):
                        res["t_python"], _ = median_time(
                            lambda: msim.simulate_ice(comb, params, L_TIMED, PROTOCOL, dt=1e-3,
                                                      backend="python"),
                            opts.python_repeats, opts.python_timeout / 2, min_repeats=1)
                else:
                    res["t_python"] = t1
                res["python_slowdown"] = res["t_python"] / res["t_simulate"]
        except _Timeout:
            res["python_status"] = f"timeout > {opts.python_timeout:.0f} s"
    log(f"  {comb.name:40s} {fmt_ms(res.get('t_simulate'))} ms  err {fmt_e(res['err_vs_kernel_ref'])}"
        f" / {fmt_e(res['err_vs_baseline_ref'])}  baseline {fmt_ms(res.get('t_baseline'))} ms"
        f"  python {fmt_ms(res.get('t_python'))} ms")
    return res


# ----------------------------------------------------------------------------------------------
# 4: OpenSim
# ----------------------------------------------------------------------------------------------
def bench_opensim(opts) -> dict:
    try:
        import opensim as osim  # noqa: F401
    except Exception as exc:  # ImportError, or a broken binary wheel
        return dict(available=False, error=f"{type(exc).__name__}: {exc}")
    try:
        osim.Logger.setLevelString("off")
    except Exception:
        pass
    out: dict = dict(available=True, version=str(getattr(osim, "__version__", osim.GetVersion())),
                     muscles={})

    def build(kind):
        model = osim.Model()
        model.setName("ice")
        model.setGravity(osim.Vec3(0, 0, 0))
        m = getattr(osim, kind)("m", 30.0, 0.015, 0.045, 0.0)
        # both path points on ground: the MTC length is fixed (isometric), 0 DOF
        m.addNewPathPoint("origin", model.getGround(), osim.Vec3(0, 0, 0))
        m.addNewPathPoint("insertion", model.getGround(), osim.Vec3(L_TIMED, 0, 0))
        model.addForce(m)
        ctrl = osim.PrescribedController()
        ctrl.setName("stimulation")
        ctrl.addActuator(m)
        f = osim.PiecewiseConstantFunction()
        for t, u in ((0.0, 0.0), (PROTOCOL.t_on, 1.0), (PROTOCOL.t_off, 0.0), (PROTOCOL.t_end, 0.0)):
            f.addPoint(t, u)
        ctrl.prescribeControlForActuator("m", f)
        model.addController(ctrl)
        state = model.initSystem()
        model.equilibrateMuscles(state)
        return model, m, state

    def one_ice(model, m, state0, acc):
        s = osim.State(state0)
        man = osim.Manager(model)
        man.setIntegratorAccuracy(acc)
        s.setTime(0.0)
        man.initialize(s)
        F = np.empty(TIMES.size)
        model.realizeDynamics(s)
        F[0] = m.getTendonForce(s)
        for k in range(1, TIMES.size):
            s = man.integrate(float(TIMES[k]))
            model.realizeDynamics(s)
            F[k] = m.getTendonForce(s)
        return F

    for kind in ("Thelen2003Muscle", "Millard2012EquilibriumMuscle"):
        try:
            model, m, st = build(kind)
            row = {}
            for acc in (1e-4, 1e-6):
                F = one_ice(model, m, st, acc)  # warm-up
                t, n = median_time(lambda: one_ice(model, m, st, acc), opts.opensim_repeats,
                                   opts.budget, min_repeats=2)
                row[f"acc {acc:g}"] = dict(t=t, n=n, F_1090=float(F[1090]), F_max=float(F.max()))
            t0 = time.perf_counter()
            model, m, st = build(kind)
            row["t_build_init"] = time.perf_counter() - t0
            out["muscles"][kind] = row
        except Exception as exc:
            out["muscles"][kind] = dict(error=f"{type(exc).__name__}: {exc}")
    return out


# ----------------------------------------------------------------------------------------------
# 5: cold start
# ----------------------------------------------------------------------------------------------
COLD_SNIPPET = (
    "import musclebench as mb; from musclebench.simulate import simulate_ice; "
    "c = mb.combination('hatze', 'haeufle2014', 'haeufle2014'); "
    "simulate_ice(c, c.parameters('piglet'), 0.0615)"
)


def _timed_run(cmd, env, cwd) -> tuple[float, int, str]:
    t0 = time.perf_counter()
    p = subprocess.run(cmd, env=env, cwd=cwd, capture_output=True, text=True)
    return time.perf_counter() - t0, p.returncode, (p.stderr or p.stdout)[-300:]


def bench_cold(opts) -> dict:
    out: dict = {}
    cache = tempfile.mkdtemp(prefix="mb-numba-cache-")
    env = dict(os.environ, NUMBA_CACHE_DIR=cache)
    try:
        py = sys.executable
        out["import_only"], _, _ = _timed_run([py, "-c", "import musclebench"], env, str(ROOT))
        out["first_empty_cache"], rc1, e1 = _timed_run([py, "-c", COLD_SNIPPET], env, str(ROOT))
        out["second_warm_cache"], rc2, e2 = _timed_run([py, "-c", COLD_SNIPPET], env, str(ROOT))
        if rc1 or rc2:
            out["error"] = e1 if rc1 else e2
        # the CLI (musclebench/cli/simulate.py), if it exists by now
        if (ROOT / "musclebench" / "cli" / "simulate.py").exists():
            exe = shutil.which("musclebench", path=str(Path(py).parent)) or None
            base = [exe] if exe else [py, "-m", "musclebench"]
            tmp = tempfile.mkdtemp(prefix="mb-cli-")
            candidates = [
                ["simulate", "--activation", "hatze", "--eccentric", "haeufle2014", "--series",
                 "haeufle2014", "--preset", "piglet", "--l-mtc", "0.0615",
                 "-o", os.path.join(tmp, "out.csv")],
                ["simulate", "--combination", "hatze/haeufle2014/haeufle2014", "--l-mtc", "0.0615",
                 "--output", os.path.join(tmp, "out.csv")],
                ["simulate", "hatze/haeufle2014/haeufle2014", "--length", "61.5"],
                ["simulate", "hatze/haeufle2014/haeufle2014"],
            ]
            out["cli"] = dict(tried=[])
            for args in candidates:
                t, rc, err = _timed_run(base + args, env, tmp)
                out["cli"]["tried"].append(dict(args=args, rc=rc, seconds=t, tail=err[-200:]))
                if rc == 0:
                    out["cli"]["command"] = " ".join(["musclebench"] + args)
                    out["cli"]["seconds"] = t
                    out["cli"]["seconds_again"], _, _ = _timed_run(base + args, env, tmp)
                    # as users see it: the default numba cache (musclebench/__pycache__)
                    out["cli"]["seconds_default_cache"], _, _ = _timed_run(
                        base + args, dict(os.environ), tmp)
                    out["snippet_default_cache"], _, _ = _timed_run(
                        [py, "-c", COLD_SNIPPET], dict(os.environ), str(ROOT))
                    break
            shutil.rmtree(tmp, ignore_errors=True)
        else:
            out["cli"] = "musclebench/cli/simulate.py does not exist yet: skipped"
    finally:
        shutil.rmtree(cache, ignore_errors=True)
    return out


# ----------------------------------------------------------------------------------------------
# report
# ----------------------------------------------------------------------------------------------
def print_report(meta, rows, osim_res, cold, opts, log):
    log("")
    log("=" * 118)
    log("1-3. One piglet ICE (l_MTC 61.5 mm, 0.1/1.1/1.5 s, 1501 samples); times are medians per ICE")
    log(f"     errors: max |dF_MTC| [N] over the 8 MODEL.md lengths vs kernel@rtol{REF_RTOL_KERNEL:g} "
        f"(ref K) and vs independent baseline@rtol{REF_RTOL_BASELINE:g} (ref B)")
    log("=" * 118)
    hdr = (f"{'combination':37s} {'steps':>6s} {'simulate':>9s} {'(min)':>7s} {'kernel':>8s} "
           f"{'err refK':>8s} "
           f"{'err refB':>8s} {'K vs B':>8s} | {'base rtol':>9s} {'base err':>8s} {'base-mb':>8s} "
           f"{'base ms':>8s} {'ratio':>6s} | {'python ms':>9s} {'slow':>5s}")
    for group, sel in (("damped", False), ("undamped (stiff / near-singular)", True)):
        log(f"-- {group}")
        log(hdr)
        for r in rows:
            if r["undamped"] != sel:
                continue
            ratio = r.get("ratio")
            slow = r.get("python_slowdown")
            log(f"{r['name']:37s} {r['steps_61_5']:6d} {fmt_ms(r.get('t_simulate')):>9s} "
                f"{fmt_ms(r.get('t_simulate_min')):>7s} "
                f"{fmt_ms(r.get('t_kernel')):>8s} {fmt_e(r['err_vs_kernel_ref']):>8s} "
                f"{fmt_e(r['err_vs_baseline_ref']):>8s} {fmt_e(r['refs_agree']):>8s} | "
                f"{(format(r['baseline_rtol'], 'g') + ('' if r['baseline_method'] == 'RK45' else ' ' + r['baseline_method'][0]) if r.get('baseline_rtol') else '-'):>9s} "
                f"{fmt_e(r.get('baseline_err')):>8s} {fmt_e(r.get('baseline_vs_musclebench')):>8s} "
                f"{fmt_ms(r.get('t_baseline')):>8s} "
                f"{(f'{ratio:.0f}x' if ratio else '-'):>6s} | {fmt_ms(r.get('t_python')):>9s} "
                f"{(f'{slow:.0f}x' if slow else '-'):>5s}")
    if HAS_FORCE_ONLY:
        log("-- kernel force_only=True mode (F_MTC from the dense output of l_CE and v_CE, as used by fits)")
        for r in rows:
            if r.get("t_kernel_fonly"):
                log(f"   {r['name']:37s} {fmt_ms(r['t_kernel_fonly']):>8s} ms   max|dF| vs ref K "
                    f"{fmt_e(r.get('err_fonly_vs_kernel_ref'))} N")
    log("   steps = accepted DP5 steps at 61.5 mm; simulate = simulate_ice() median (min); kernel = "
        "raw kernels.simulate_kernel call;")
    log("   K vs B = the two references against each other; base = solve_ivp baseline "
        "(RK45; L = LSODA, R = Radau) at 'base rtol';")
    log("   base-mb = max |dF| baseline vs musclebench (cross-check); ratio = base ms / simulate ms;"
        " slow = python path / compiled.")

    log("")
    log("-- per-length status: mm: accepted steps at the default tolerance (undamped: + one warm call's "
        "time); reference status where not ok")
    for r in rows:
        parts = []
        for L, d in r["per_length"].items():
            if d["musclebench"] == "ok":
                s = f"{L}: {d['steps']}" + (f" ({fmt_ms(d['seconds'])} ms)" if r["undamped"] else "")
            else:
                s = f"{L}: {d['musclebench']}"
            if d["kernel_ref"] != "ok":
                s += f" [refK {d['kernel_ref']}]"
            if d["baseline_ref"] != "ok":
                s += f" [refB {d['baseline_ref']}]"
            parts.append(s)
        log(f"{r['name']:37s} " + ", ".join(parts))
        if r["preset_vs_model_md"]:
            log(f"{'':37s} preset differs from MODEL.md: {r['preset_vs_model_md']}")
        fails = [c for c in r.get("baseline_calibration", []) if c["failures"]]
        for c in fails:
            log(f"{'':37s} baseline {c['method']} rtol {c['rtol']:g}: "
                + "; ".join(c["failures"])[:160])

    log("")
    log("-- targets (damped combinations; undamped ones reported above, not held to the target)")
    damped = [r for r in rows if not r["undamped"]]
    ok_all = True
    for r in damped:
        t = r.get("t_simulate")
        e = max(x for x in (r["err_vs_kernel_ref"], r["err_vs_baseline_ref"]) if x is not None) \
            if (r["err_vs_kernel_ref"] is not None or r["err_vs_baseline_ref"] is not None) else None
        pt = t is not None and t * 1e3 <= TARGET_MS
        pe = e is not None and e <= TARGET_DF and r["n_ok_lengths"] == len(LENGTHS)
        pr = (r.get("ratio") or 0) >= TARGET_RATIO
        ok_all &= pt and pe and pr
        r["pass"] = dict(time=pt, error=pe, ratio=pr)
        log(f"{r['name']:37s} time {fmt_ms(t):>7s} ms <= {TARGET_MS} ms: {'PASS' if pt else 'FAIL'}"
            f"   max|dF| {fmt_e(e):>8s} <= {TARGET_DF:g} N: {'PASS' if pe else 'FAIL'}"
            f"   ratio {(r.get('ratio') or 0):5.0f}x >= {TARGET_RATIO:.0f}x: {'PASS' if pr else 'FAIL'}")
    meds = [r["t_simulate"] for r in damped if r.get("t_simulate")]
    if meds:
        log(f"median over damped combinations: {statistics.median(meds) * 1e3:.3f} ms per ICE;"
            f" slowest {max(meds) * 1e3:.3f} ms")
    if damped:
        log(f"overall (damped): {'PASS' if ok_all else 'FAIL'}")

    log("")
    log("=" * 118)
    log("4. OpenSim peer (isometric, l_MTC 61.5 mm, F_max 30 N, l_opt 0.015 m, l_s 0.045 m, "
        "excitation 1 on [0.1, 1.1) s, output every 1 ms)")
    if not osim_res.get("available"):
        log(f"   opensim not available: {osim_res.get('error', osim_res.get('skipped'))}")
    else:
        ref = [r for r in rows if r["name"] == "zajac/haeufle2014/haeufle2014"]
        mbt = ref[0].get("t_simulate") if ref else None
        log(f"   opensim {osim_res['version']}; musclebench zajac/haeufle2014/haeufle2014: "
            f"{fmt_ms(mbt)} ms per ICE")
        for kind, row in osim_res["muscles"].items():
            if "error" in row:
                log(f"   {kind:30s} error: {row['error']}")
                continue
            for acc, d in row.items():
                if not acc.startswith("acc"):
                    continue
                rel = f"  ({d['t'] / mbt:.0f}x musclebench)" if mbt else ""
                log(f"   {kind:30s} {acc:9s} {fmt_ms(d['t']):>8s} ms per ICE{rel}"
                    f"   F(1.09 s) {d['F_1090']:.2f} N (n={d['n']})")
            log(f"   {kind:30s} model build + initSystem + equilibrateMuscles: "
                f"{fmt_ms(row['t_build_init'])} ms")

    log("")
    log("=" * 118)
    log("5. cold start (fresh interpreter; NUMBA_CACHE_DIR = new empty temp dir, then reused)")
    if cold.get("skipped"):
        log(f"   {cold['skipped']}")
    else:
        log(f"   python -c 'import musclebench'                          {cold['import_only']:.2f} s")
        log(f"   import + simulate_ice, empty numba cache (compiles)     {cold['first_empty_cache']:.2f} s")
        log(f"   import + simulate_ice, second run (on-disk cache)       {cold['second_warm_cache']:.2f} s")
        if cold.get("error"):
            log(f"   error: {cold['error']}")
        cli = cold.get("cli")
        if isinstance(cli, str):
            log(f"   CLI: {cli}")
        elif cli and cli.get("command"):
            log(f"   CLI `{cli['command'].replace(tempfile.gettempdir(), '$TMP')}`")
            log(f"       first after the snippet runs (same new cache)            {cli['seconds']:.2f} s")
            log(f"       again                                                    {cli['seconds_again']:.2f} s")
            log(f"       with the default numba cache (what a user sees)          "
                f"{cli['seconds_default_cache']:.2f} s")
            log(f"   import + simulate_ice with the default numba cache          "
                f"{cold['snippet_default_cache']:.2f} s")
        elif cli:
            log("   CLI exists but none of the tried command lines succeeded: "
                + "; ".join(f"{' '.join(t['args'])} -> rc {t['rc']}" for t in cli["tried"]))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="fewer repeats (about 2-3 minutes)")
    ap.add_argument("--json", metavar="FILE", help="also write all results as JSON")
    ap.add_argument("--only", metavar="SUBSTR", help="only combinations whose name contains this")
    ap.add_argument("--no-opensim", action="store_true")
    ap.add_argument("--no-cold", action="store_true")
    opts = ap.parse_args(argv)
    opts.repeats = 50 if opts.quick else 400
    opts.budget = 1.0 if opts.quick else 4.0
    opts.baseline_repeats = 3 if opts.quick else 9
    opts.python_repeats = 2 if opts.quick else 5
    opts.python_timeout = 30.0 if opts.quick else 120.0
    opts.opensim_repeats = 2 if opts.quick else 5
    opts.ref_timeout = 60.0
    opts.ladder = (1e-5, 1e-6, 1e-7, 3e-8, 1e-8, 3e-9, 1e-9, 3e-10, 1e-10)
    opts.ladder_undamped = (1e-6, 1e-7, 1e-8, 1e-9)

    def log(s=""):
        print(s, flush=True)

    meta = dict(
        date_utc=_dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        python=platform.python_version(), platform=platform.platform(),
        cpus=os.cpu_count(), OPENBLAS_CORETYPE=os.environ.get("OPENBLAS_CORETYPE"),
        musclebench=mb.__version__, rtol_default=msim.RTOL,
        atol_l=msim.ATOL_L, atol_x=msim.ATOL_X, quick=opts.quick,
        loadavg_start=" ".join(f"{x:.1f}" for x in os.getloadavg()),
    )
    try:
        import numba
        import scipy
        meta.update(numba=numba.__version__, scipy=scipy.__version__, numpy=np.__version__)
    except Exception:
        pass
    try:
        meta["git"] = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"],
                                     capture_output=True, text=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(ROOT), "status", "--porcelain", "--",
                                "musclebench/kernels.py", "musclebench/simulate.py"],
                               capture_output=True, text=True).stdout.split()
        meta["uncommitted"] = ",".join(d for d in dirty if d.endswith(".py")) or "none"
    except Exception:
        pass
    log("musclebench simulate benchmark  " + "  ".join(f"{k}={v}" for k, v in meta.items()))

    combs = [c for c in mb.combinations() if not opts.only or opts.only in c.name]
    t0 = time.perf_counter()
    for c in combs:  # warm-up: JIT or load the numba cache for every kernel variant
        run_ice(c, c.parameters("piglet"), L_TIMED)
        run_ice(c, c.parameters("piglet"), L_TIMED, rtol=1e-9)
    meta["warmup_s"] = time.perf_counter() - t0
    log(f"warm-up (compile or load cache, all combinations): {meta['warmup_s']:.2f} s")

    rows = []
    for c in combs:
        rows.append(bench_combination(c, opts, log))

    osim_res = dict(available=False, skipped="--no-opensim") if opts.no_opensim else bench_opensim(opts)
    cold = dict(skipped="--no-cold") if opts.no_cold else bench_cold(opts)
    meta["loadavg_end"] = " ".join(f"{x:.1f}" for x in os.getloadavg())
    meta["runtime_s"] = round(time.perf_counter() - t0, 1)
    print_report(meta, rows, osim_res, cold, opts, log)
    log(f"\nload average at start / end: {meta['loadavg_start']} / {meta['loadavg_end']} "
        f"(on {meta['cpus']} CPUs; timings above are inflated if it exceeds the CPU count)")
    if opts.json:
        with open(opts.json, "w") as fh:
            json.dump(dict(meta=meta, combinations=rows, opensim=osim_res, cold_start=cold), fh,
                      indent=1, default=lambda o: None)
        log(f"\nwrote {opts.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
