#!/usr/bin/env python
"""Benchmark of ``musclebench recover datasets/piglet``: model recovery of all 12 built-in
combinations (default settings: 2 replicates per generating combination, every combination
refitted to every replicate).

Prints the wall time of a fresh ``musclebench recover`` process on all cores (the comparison
included) next to its target (10 minutes), the confusion matrix, and which combinations the
protocol recovers and which it confuses.

    python benchmarks/bench_recover.py [--replicates 2] [--json FILE]
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PIGLET = ROOT / "datasets" / "piglet"
TARGET_S = 600.0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--replicates", type=int, default=2)
    ap.add_argument("--json", metavar="FILE")
    args = ap.parse_args(argv)
    cmd = [sys.executable, "-m", "musclebench", "recover", str(PIGLET), "--replicates",
           str(args.replicates), "--format", "json"]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(f"recover failed ({proc.returncode}):\n{proc.stderr[-2000:]}")
    blob = json.loads(proc.stdout)
    print(f"musclebench recover datasets/piglet --replicates {args.replicates}: "
          f"{len(blob['generators'])} generating x {len(blob['combinations'])} refitted")
    print(f"{'wall time [s]':<30}{wall:>12.1f}{TARGET_S:>10.0f}   "
          f"{'met' if wall <= TARGET_S else 'MISSED'}")
    print()
    for row in blob["rows"]:
        rec = row["recovered"]
        print(f"{row['generating']:<38} recovered {rec if rec is None else f'{rec:.2f}':>5}  "
              f"winners: {row['winners']}")
    print()
    for s in blob["sentences"]:
        print(s)
    if args.json:
        Path(args.json).write_text(json.dumps(dict(blob, wall_s=wall, target_s=TARGET_S),
                                              indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
