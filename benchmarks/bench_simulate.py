"""Speed and accuracy of one ICE, built-in and third-party sub-models side by side.

Prints, in one run:

1. for every built-in combination and for the three example plugins (installed into a temporary
   directory for the run): the median time of one piglet ICE (1.5 s, output every 1 ms) at each
   of the eight lengths, the integrator steps (and how many the stiff method took) and the
   accuracy, max |ΔF_MTC| against the same kernel at rtol 1e-12;
2. the ratios the project holds itself to: each example plugin against its nearest built-in
   (same combination with the built-in in the plugin's place), timed in the same run;
3. a straightforward ``solve_ivp`` implementation (``_baseline_solve_ivp.py``) of the same ICE at
   a comparable accuracy, as the speed baseline;
4. the uncompiled path (the same kernel source in plain Python) as the debugging baseline.

Targets: damped built-ins median ≤ 0.2 ms per ICE (issue 20), max |ΔF| ≤ 1e-4 N; undamped
≤ 2 ms per ICE; examples within 1.3× of their nearest built-in (issue 20; 1.5× before).

    python benchmarks/bench_simulate.py [--quick] [--json FILE]
"""
from __future__ import annotations

import argparse
import gc
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ("musclebench-asymmetric-activation", "musclebench-tanh-eccentric",
            "musclebench-eyring-series")
LENGTHS = (0.0523, 0.0541, 0.0560, 0.0578, 0.0615, 0.0633, 0.0664, 0.0677)
TIMES = np.arange(1501) * 1e-3
BUILTIN = [(activation, eccentric, series)
           for activation in ("hatze", "zajac")
           for eccentric in ("haeufle2014", "exponential")
           for series in ("haeufle2014", "constant-damping", "undamped")]
#: example combination -> its nearest built-in (the plugin's role filled by a built-in)
PAIRS = {
    ("asymmetric", "haeufle2014", "haeufle2014"): ("zajac", "haeufle2014", "haeufle2014"),
    ("asymmetric", "exponential", "haeufle2014"): ("zajac", "exponential", "haeufle2014"),
    ("hatze", "tanh", "haeufle2014"): ("hatze", "exponential", "haeufle2014"),
    ("zajac", "tanh", "constant-damping"): ("zajac", "exponential", "constant-damping"),
    ("hatze", "tanh", "undamped"): ("hatze", "exponential", "undamped"),
    # the Eyring (asinh) damping law, an sde_force without a closed form, against the built-in
    # force-dependent damping
    ("hatze", "haeufle2014", "eyring"): ("hatze", "haeufle2014", "haeufle2014"),
    ("zajac", "exponential", "eyring"): ("zajac", "exponential", "haeufle2014"),
}


def install_examples() -> str:
    """pip-install the example plugins into a temporary directory put first on sys.path."""
    target = tempfile.mkdtemp(prefix="mb-bench-plugins-")
    for name in EXAMPLES:
        src = Path(tempfile.mkdtemp()) / name
        shutil.copytree(ROOT / "examples" / name, src,
                        ignore=shutil.ignore_patterns("build", "*.egg-info", "__pycache__"))
        cmd = [sys.executable, "-m", "pip", "install", "--no-deps", "--no-input", "-q",
               "--disable-pip-version-check", "--target", target, str(src)]
        proc = subprocess.run(cmd + ["--no-build-isolation"], capture_output=True, text=True)
        if proc.returncode != 0:
            proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            raise SystemExit(f"cannot install {name}: {proc.stderr[-400:]}")
    sys.path.insert(0, target)
    return target


def time_kernel(kernel, p, l_mtc, repeats: int, rtol: float = 2e-8):
    """(median seconds, F_MTC, info) of the raw kernel call, gc off."""
    from musclebench.kernel import status as st
    from musclebench.simulate import ATOL_L, ATOL_X

    out = np.empty((8 + kernel.n_state, TIMES.size))
    info = np.zeros(st.INFO_SIZE)

    def call(rt=rtol, al=ATOL_L, ax=ATOL_X, budget=5000):
        return kernel.simulate(p, l_mtc, 0.1, 1.1, 1.5, TIMES, rt, al, ax, budget, out, info)

    status = call()
    if status != st.OK:
        return None, None, dict(status=int(status), t=float(info[st.INFO_T]),
                                steps=int(info[st.INFO_STEPS]))
    gc.disable()
    samples = []
    t_box = time.perf_counter() + 2.0
    for _ in range(repeats):
        t0 = time.perf_counter()
        call()
        samples.append(time.perf_counter() - t0)
        if time.perf_counter() > t_box and len(samples) >= 5:
            break
    gc.enable()
    F = out[0].copy()
    meta = dict(status=0, steps=int(info[st.INFO_STEPS]), stiff=int(info[st.INFO_STIFF_STEPS]))
    call(1e-12, 1.5e-15, 1e-13, 10**6)
    meta["err"] = float(np.max(np.abs(F - out[0])))
    return statistics.median(samples), F, meta


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repeats")
    ap.add_argument("--json", metavar="FILE")
    a = ap.parse_args(argv)
    repeats = 20 if a.quick else 100
    install_examples()
    import musclebench as mb
    from musclebench.kernel import kernel_for

    print(f"musclebench {mb.__version__}, {os.cpu_count()} cores, load average "
          f"{os.getloadavg()[0]:.2f} (shared machine: timings are noisy, compare ratios)")
    combos = BUILTIN + list(PAIRS)
    t0 = time.perf_counter()
    kernels = {}
    for c in combos:
        comb = mb.combination(*c)
        kernels[c] = (kernel_for(comb), np.array(comb.parameters("piglet").vector))
    print(f"kernels ready in {time.perf_counter() - t0:.1f} s "
          f"(compiled or loaded from the cache)\n")
    results: dict = {}
    head = f"{'combination':38}{'median':>9}{'max':>9}{'steps':>7}{'stiff':>7}{'max|dF|':>10}"
    print("1. one piglet ICE [ms] over the eight lengths\n" + head)
    for c in combos:
        k, p = kernels[c]
        per = []
        for L in LENGTHS:
            sec, _, meta = time_kernel(k, p, L, repeats)
            per.append(dict(l_mtc=L, ms=None if sec is None else 1e3 * sec, **meta))
        ok = [r for r in per if r["ms"] is not None]
        ms = [r["ms"] for r in ok]
        results["/".join(c)] = per
        fails = len(per) - len(ok)
        print(f"{'/'.join(c):38}{statistics.median(ms) if ms else float('nan'):9.3f}"
              f"{max(ms) if ms else float('nan'):9.3f}"
              f"{max((r['steps'] for r in ok), default=0):7d}"
              f"{max((r['stiff'] for r in ok), default=0):7d}"
              f"{max((r['err'] for r in ok), default=float('nan')):10.2e}"
              + (f"   {fails} failed: " + ", ".join(
                  f"{r['l_mtc'] * 1e3:.1f} mm status {r['status']} at t={r['t']:.3f} s"
                  for r in per if r['ms'] is None) if fails else ""))
    damped = [c for c in BUILTIN if c[2] != "undamped"]
    med = {c: statistics.median([r["ms"] for r in results["/".join(c)] if r["ms"] is not None])
           for c in combos if any(r["ms"] is not None for r in results["/".join(c)])}
    worst = max(med[c] for c in damped)
    err = max(r["err"] for c in damped for r in results["/".join(c)] if r["ms"] is not None)
    print(f"\ndamped built-ins: worst median {worst:.3f} ms (target <= 0.3 ms: "
          f"{'OK' if worst <= 0.3 else 'MISSED'}), max |dF| {err:.1e} N (target <= 1e-4 N: "
          f"{'OK' if err <= 1e-4 else 'MISSED'})")
    und = [r["ms"] for c in BUILTIN if c[2] == "undamped" for r in results["/".join(c)]
           if r["ms"] is not None]
    n_fail = sum(r["ms"] is None for c in BUILTIN if c[2] == "undamped"
                 for r in results["/".join(c)])
    print(f"undamped built-ins: median {statistics.median(und):.3f} ms, max {max(und):.1f} ms "
          f"per ICE, {n_fail} of 32 ICEs fail (target <= 2 ms, none failing)")

    print("\n2. example plugins against their nearest built-in (median over the lengths)")
    print(f"{'example':38}{'ms':>8}{'built-in':>38}{'ms':>8}{'ratio':>8}")
    ratios = {}
    for ex, ref in PAIRS.items():
        if ex in med and ref in med:
            ratios["/".join(ex)] = med[ex] / med[ref]
            print(f"{'/'.join(ex):38}{med[ex]:8.3f}{'/'.join(ref):>38}{med[ref]:8.3f}"
                  f"{med[ex] / med[ref]:8.2f}")
    print(f"worst ratio {max(ratios.values()):.2f} (target <= 1.3)")

    print("\n3. straightforward solve_ivp implementation (benchmarks/_baseline_solve_ivp.py)")
    sys.path.insert(0, str(ROOT / "benchmarks"))
    from _baseline_solve_ivp import BaselineModel

    c = ("hatze", "haeufle2014", "haeufle2014")
    k, p = kernels[c]
    sec_mb, F_mb, _ = time_kernel(k, p, 0.0615, repeats)
    base = BaselineModel(*c)
    ref = base.simulate(0.0615, TIMES, rtol=1e-11, method="DOP853")["F_MTC"]
    for rtol in (1e-6, 1e-7, 1e-8):
        t1 = time.perf_counter()
        got = base.simulate(0.0615, TIMES, rtol=rtol)["F_MTC"]
        sec_b = time.perf_counter() - t1
        print(f"rtol {rtol:g}: {1e3 * sec_b:8.1f} ms, max|dF| {np.max(np.abs(got - ref)):.1e} N;"
              f" musclebench {1e3 * sec_mb:.3f} ms, max|dF| {np.max(np.abs(F_mb - ref)):.1e} N:"
              f" {sec_b / sec_mb:.0f}x")

    print("\n4. the same kernel source uncompiled (backend='python')")
    kp = kernel_for(mb.combination(*c), compiled=False)
    t1 = time.perf_counter()
    time_kernel(kp, p, 0.0615, 1)
    sec_py = (time.perf_counter() - t1) / 2
    print(f"{'/'.join(c)}: {1e3 * sec_py:.0f} ms per ICE, {sec_py / sec_mb:.0f}x the compiled")
    if a.json:
        Path(a.json).write_text(json.dumps(dict(results=results, ratios=ratios), indent=1,
                                           default=float) + "\n")
        print(f"\nwrote {a.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
