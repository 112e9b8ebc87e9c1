"""Compile and load times of the kernels, and the cost of guarding a compiled kernel call.

Prints, in one run:

1. in an empty cache directory (a fresh temporary one unless ``--cache DIR``): the time to
   compile the integrator (once for every combination) and each of the 12 built-in
   combination kernels; then, in a second process on the same directory, the time to load
   them from the cache;
2. per compiled ICE (piglet, 1.5 s, output every 1 ms), in CPU time: the raw kernel call, the
   same call through ``simulate.run_kernel``, and the guard alone
   (:mod:`musclebench.kernel.guard`: the exception hook, and with ``exit_on_signals`` the
   C-level SIGINT/SIGTERM handler the command line installs around every compiled call).

    python benchmarks/bench_compile.py [--cache DIR] [--json FILE]
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

BUILTIN = [(a, e, s) for a in ("hatze", "zajac") for e in ("haeufle2014", "exponential")
           for s in ("haeufle2014", "constant-damping", "undamped")]


def compile_times() -> dict:
    """In this process: the integrator, then every built-in kernel (seconds each)."""
    import musclebench as mb
    from musclebench.kernel import compose

    t = time.perf_counter()
    compose._compiled_integrator()
    out = {"integrator": time.perf_counter() - t, "kernels": {}}
    for names in BUILTIN:
        comb = mb.combination(*names)
        t = time.perf_counter()
        k = compose.kernel_for(comb)
        out["kernels"][comb.name] = time.perf_counter() - t
        assert k.compiled, k.reason
    return out


def call_costs(names=("hatze", "haeufle2014", "haeufle2014"), n: int = 200) -> dict:
    """CPU time per call [ms] of the raw kernel, of run_kernel, and of the guard [µs]."""
    import numpy as np

    import musclebench as mb
    from musclebench.kernel import guard, kernel_for
    from musclebench.kernel import status as st
    from musclebench.simulate import ATOL_L, ATOL_X, RTOL, Protocol, run_kernel

    comb = mb.combination(*names)
    pv = np.array(comb.parameters("piglet").vector)
    k = kernel_for(comb)
    t = np.arange(1501) * 1e-3
    out, info, prot = np.empty((8 + k.n_state, t.size)), np.zeros(st.INFO_SIZE), Protocol()

    def raw():
        k.simulate(pv, 0.0615, prot.t_on, prot.t_off, prot.t_end, t, RTOL, ATOL_L, ATOL_X,
                   5000, out, info)

    def guarded():
        run_kernel(k, comb, pv, 0.0615, prot, t, RTOL, 5000, out, info)

    def bare():
        guard.enter()
        guard.leave()

    def per_call(f, m):
        f()
        best = float("inf")
        for _ in range(5):
            t0 = time.process_time()
            for _ in range(m):
                f()
            best = min(best, (time.process_time() - t0) / m)
        return best

    res = {"raw_ms": per_call(raw, n) * 1e3, "run_kernel_ms": per_call(guarded, n) * 1e3,
           "guard_us": per_call(bare, 20000) * 1e6}
    guard.exit_on_signals(True)
    try:
        res["guard_with_signal_handler_us"] = per_call(bare, 20000) * 1e6
        res["run_kernel_with_signal_handler_ms"] = per_call(guarded, n) * 1e3
    finally:
        guard.exit_on_signals(False)
    return res


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cache", help="cache directory (default: a new, empty temporary one)")
    ap.add_argument("--json", help="also write the figures to this file")
    ap.add_argument("--part", choices=("compile", "calls"), help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.part == "compile":
        print(json.dumps(compile_times()))
        return
    if args.part == "calls":
        print(json.dumps(call_costs()))
        return
    cache = args.cache or tempfile.mkdtemp(prefix="mb-bench-compile-")
    env = {**os.environ, "MUSCLEBENCH_CACHE_DIR": cache}
    runs = []
    for label in ("compile (empty cache)", "load (warm cache)"):
        proc = subprocess.run([sys.executable, __file__, "--part", "compile"], env=env,
                              capture_output=True, text=True, check=True)
        runs.append(json.loads(proc.stdout.strip().splitlines()[-1]))
        r = runs[-1]
        ks = sorted(r["kernels"].values())
        print(f"{label}: integrator {r['integrator']:.2f} s; 12 kernels {sum(ks):.1f} s, "
              f"each {ks[0]:.2f}-{ks[-1]:.2f} s (median {ks[len(ks) // 2]:.2f} s)")
    proc = subprocess.run([sys.executable, __file__, "--part", "calls"], env=env,
                          capture_output=True, text=True, check=True)
    calls = json.loads(proc.stdout.strip().splitlines()[-1])
    print("per compiled ICE (CPU time): raw {raw_ms:.3f} ms, through run_kernel "
          "{run_kernel_ms:.3f} ms ({run_kernel_with_signal_handler_ms:.3f} ms with the signal "
          "handler); the guard alone {guard_us:.2f} us ({guard_with_signal_handler_us:.2f} us "
          "with the signal handler)".format(**calls))
    print(f"load average: {os.getloadavg()}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"compile": runs[0], "load": runs[1], "calls": calls}, fh, indent=1)


if __name__ == "__main__":
    main()
