#!/usr/bin/env python
"""Benchmark of issue 20, "Answers in seconds": the default comparison with exact derivatives
and the evidence-led fit budget, against the earlier algorithm in the same run.

Run from the repository root::

    python benchmarks/bench_answers.py              # parts 1-3 (~5 min on 2 idle cores)
    python benchmarks/bench_answers.py --evidence   # also --cv, --bootstrap 50, --subsets
    python benchmarks/bench_answers.py --json out.json

What is measured, each figure beside its baseline:

1. ``musclebench compare datasets/piglet`` (defaults: exact Jacobian from the kernel's forward
   sensitivities, fits far behind stopped after their first round) against
   ``--exhaustive --jacobian fd`` (every fit refined, forward-difference Jacobian: the
   algorithm of the previous release) in fresh interpreters, same session. Target ≤ 10 s; the
   two must agree on the best combination, its SSE (30.1139 N²) and the order of the six
   Hatze combinations.
2. Cold start: the default comparison with empty kernel and numba caches, against part 1's
   warm time (target ≤ 1.5×); then, in a fresh process with the warm cache, the time until a
   combination of compiled sub-models is ready (target ≤ 1 s).
3. Per-ICE time of the damped built-ins on one piglet ICE (min of repeats; target ≤ 0.2 ms).
4. (``--evidence``) ``--cv``, ``--bootstrap 50`` and ``--subsets backward`` wall times against
   their targets (60, 60 and 45 s).
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
DATASET = ROOT / "datasets" / "piglet"
TRUTH_SSE = 30.1139


def _hr(title: str) -> None:
    print(f"\n== {title} " + "=" * max(0, 74 - len(title)))


def cli_compare(extra: list[str], env: dict | None = None) -> tuple[float, dict]:
    """Wall time and JSON of ``musclebench compare datasets/piglet EXTRA`` in a fresh
    interpreter."""
    args = [sys.executable, "-m", "musclebench", "compare", str(DATASET), "--format", "json",
            *extra]
    t0 = time.perf_counter()
    proc = subprocess.run(args, capture_output=True, text=True, cwd=ROOT,
                          env={**os.environ, **(env or {})})
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(f"compare {' '.join(extra)} failed ({proc.returncode}):\n{proc.stderr}")
    return wall, json.loads(proc.stdout)


def summary(blob: dict) -> dict:
    rows = blob["ranking"]
    fits = blob["fits"]
    return {
        "best": rows[0]["combination"], "best_sse": rows[0]["sse"],
        "hatze_order": [r["combination"] for r in rows if r["activation"] == "hatze"],
        "behind": [r["combination"] for r in rows if r.get("budget") == "behind"],
        "nfev": int(sum(f.get("nfev", 0) for f in fits.values())),
        "fit_seconds": float(sum(f.get("seconds", 0.0) for f in fits.values())),
        "sse": {r["combination"]: r["sse"] for r in rows},
    }


def part_compare() -> dict:
    _hr("1. compare datasets/piglet: defaults vs the earlier algorithm (same session)")
    cli_compare(["--activation", "hatze", "--eccentric", "haeufle2014", "--series",
                 "haeufle2014", "--starts", "1", "--max-starts", "1"])  # warm the kernels
    new_s, new = cli_compare([])
    old_s, old = cli_compare(["--exhaustive", "--jacobian", "fd"])
    a, b = summary(new), summary(old)
    print(f"{'':34s} {'defaults':>12s} {'--exhaustive --jacobian fd':>28s}")
    print(f"{'wall [s]':34s} {new_s:12.1f} {old_s:28.1f}   ratio {old_s / new_s:.2f}x; "
          f"target <= 10 s: {'met' if new_s <= 10 else 'MISSED'}")
    print(f"{'CPU of the fits [s]':34s} {a['fit_seconds']:12.1f} {b['fit_seconds']:28.1f}")
    print(f"{'residual evaluations':34s} {a['nfev']:12d} {b['nfev']:28d}")
    print(f"best combination: {a['best']} (defaults), {b['best']} (earlier)")
    print(f"{'best SSE [N^2]':34s} {a['best_sse']:12.6f} {b['best_sse']:28.6f}   "
          f"(today's: {TRUTH_SSE})")
    print(f"fits stopped as behind: {len(a['behind'])} ({', '.join(a['behind']) or 'none'})")
    same_order = a["hatze_order"] == b["hatze_order"]
    print(f"order of the six Hatze combinations identical: {same_order}")
    if not same_order:
        print("  defaults:  ", a["hatze_order"])
        print("  earlier:   ", b["hatze_order"])
    worse = {c: (a["sse"][c], b["sse"][c]) for c in a["sse"]
             if c in b["sse"] and a["sse"][c] > b["sse"][c] * (1 + 1e-3)}
    print(f"combinations whose SSE is > 0.1 % worse than the earlier algorithm's: "
          f"{len(worse)} (all of them 'behind': {set(worse) <= set(a['behind'])})")
    return {"defaults_s": new_s, "earlier_s": old_s, "defaults": a, "earlier": b,
            "same_hatze_order": same_order, "worse": worse}


def part_cold(warm_s: float) -> dict:
    _hr("2. cold start: empty kernel and numba caches vs warm")
    cache = tempfile.mkdtemp(prefix="mb-cold-")
    cold_s, _ = cli_compare([], {"MUSCLEBENCH_CACHE_DIR": cache})
    print(f"cold {cold_s:.1f} s vs warm {warm_s:.1f} s: {cold_s / warm_s:.2f}x; "
          f"target <= 1.5x: {'met' if cold_s <= 1.5 * warm_s else 'MISSED'}")
    return {"cold_s": cold_s, "warm_s": warm_s, "ratio": cold_s / warm_s}


_READY = """
import time
t = time.perf_counter()
import musclebench as mb
from musclebench.kernel.compose import kernel_for
t1 = time.perf_counter()
kernel_for(mb.combination("zajac", "haeufle2014", "undamped"))
t2 = time.perf_counter()
kernel_for(mb.combination("hatze", "exponential", "constant-damping"))
t3 = time.perf_counter()
print(t1 - t, t2 - t1, t3 - t2)
"""


def part_ready() -> dict:
    """A combination of compiled sub-models in a fresh process (warm cache): no compiling."""
    _hr("2b. a combination of compiled sub-models, fresh process, warm cache")
    proc = subprocess.run([sys.executable, "-c", _READY], capture_output=True, text=True,
                          cwd=ROOT, check=True)
    imp, first, further = (float(v) for v in proc.stdout.split())
    print(f"import {imp:.2f} s; first kernel (loads the integrator and 3 sub-models) "
          f"{first:.2f} s; a further combination {further:.3f} s; target <= 1 s: "
          f"{'met' if first <= 1.0 else 'MISSED'}")
    return {"import_s": imp, "first_s": first, "further_s": further}


def part_ice(repeats: int = 300) -> dict:
    _hr("3. one piglet ICE (1.5 s, 1 ms output), damped built-ins, min of repeats")
    import musclebench as mb
    from musclebench.kernel import status as st
    from musclebench.kernel.compose import kernel_for

    out = {}
    for act in ("hatze", "zajac"):
        for ecc in ("haeufle2014", "exponential"):
            for ser in ("haeufle2014", "constant-damping"):
                comb = mb.combination(act, ecc, ser)
                p = comb.parameters("piglet")
                k = kernel_for(comb)
                vec = np.array(p.vector)
                times = np.arange(0, 1.5005, 0.001)
                buf = np.empty((8 + k.n_state, times.size))
                info = np.zeros(st.INFO_SIZE)
                best = np.inf
                for _ in range(repeats):
                    t = time.perf_counter()
                    k.simulate(vec, 0.0615, 0.1, 1.1, 1.5, times, 2e-8, 1e-10, 1e-9, 5000,
                               buf, info)
                    best = min(best, time.perf_counter() - t)
                out[comb.name] = best * 1e3
                print(f"{comb.name:42s} {best * 1e3:6.3f} ms   target <= 0.2 ms: "
                      f"{'met' if best * 1e3 <= 0.2 else 'missed'}")
    return out


def part_evidence() -> dict:
    _hr("4. evidence on datasets/piglet")
    out = {}
    for label, extra, target in (("--cv", ["--cv"], 60), ("--bootstrap 50",
                                 ["--bootstrap", "50"], 60),
                                 ("--subsets backward", ["--subsets", "backward"], 45)):
        wall, _ = cli_compare(extra)
        out[label] = wall
        print(f"{label:22s} {wall:7.1f} s (comparison included)   target <= {target} s: "
              f"{'met' if wall <= target else 'MISSED'}")
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--evidence", action="store_true", help="also time --cv, --bootstrap 50, "
                    "--subsets backward")
    ap.add_argument("--json", type=Path, help="write the figures as JSON")
    args = ap.parse_args()
    print(f"python {platform.python_version()}, {os.cpu_count()} cores, load "
          f"{os.getloadavg()[0]:.2f}")
    res = {"compare": part_compare()}
    res["cold"] = part_cold(res["compare"]["defaults_s"])
    res["ready"] = part_ready()
    res["ice_ms"] = part_ice()
    if args.evidence:
        res["evidence"] = part_evidence()
    if args.json:
        args.json.write_text(json.dumps(res, indent=1, default=str))


if __name__ == "__main__":
    main()
