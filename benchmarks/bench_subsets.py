#!/usr/bin/env python
"""Benchmark of ``musclebench compare --subsets``: the cost of parameter-subset selection on
``datasets/piglet`` next to the comparison it follows, and what it selects.

Runs, in fresh processes on all cores, ``musclebench compare datasets/piglet --output DIR`` (the
baseline) and then ``... --subsets DIRECTION --output DIR --resume`` (the comparison's fits are
reused, so the second time is the search alone), and prints both wall times, their ratio, the
fits the searches ran, and per combination the parameters held at their preset values.

    python benchmarks/bench_subsets.py [--direction backward|forward] [--dataset PATH]
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def run(cmd: list[str]) -> float:
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
    if proc.returncode != 0:
        sys.exit(f"failed: {' '.join(cmd)}\n{proc.stderr}")
    return time.perf_counter() - t0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--direction", choices=("backward", "forward"), default="backward")
    ap.add_argument("--dataset", default=str(ROOT / "datasets" / "piglet"))
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        base = [sys.executable, "-m", "musclebench", "compare", args.dataset, "--output", tmp,
                "--format", "csv"]
        t_compare = run(base)
        t_search = run(base + ["--subsets", args.direction, "--resume"])
        blob = json.loads((Path(tmp) / "ranking.json").read_text())["subsets"]
    rows = blob["ranking"]
    fits = sum(r["fits"] for r in rows)
    print(f"dataset {args.dataset}, {args.direction} selection")
    print(f"{'compare (baseline)':>28}: {t_compare:7.1f} s")
    print(f"{'subset search alone':>28}: {t_search:7.1f} s  ({fits} fits of one warm start; "
          f"{t_search / t_compare:.2f}x the comparison)")
    for r in rows:
        print(f"  {r['rank'] or '-':>2} {r['combination']:<36} k={r['k']} "
              f"dAIC_eff={r['delta_aic_eff'] if r['delta_aic_eff'] is None else round(r['delta_aic_eff'], 1)} "
              f"vs full {r['delta_full'] if r['delta_full'] is None else round(r['delta_full'], 2)}"
              f"  held: {r['held'] or '-'}" + (f"  ({r['message'][:80]})" if r['message'] else ""))
    for line in [s for s in blob.get("selections", {}).values() if s.get("refits")]:
        print(f"  refitted (missed optimum): {line['combination']}: {line['refits']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
