#!/usr/bin/env python
"""Benchmark of the verdict's evidence: ``compare --cv`` and ``compare --bootstrap N``.

Prints, per dataset, the wall time of each command (a fresh ``musclebench compare`` process on
all cores, the comparison itself included) next to its target, and whether the outcome meets
the target of the issue "Rankings a referee would accept":

- ``datasets/piglet`` (synthetic, truth hatze/haeufle2014/haeufle2014): cross-validation ranks
  the generating combination first; the bootstrap gives the generating activation model a win
  frequency of at least 0.95;
- the measured piglet curves (imported from ``../shared/research-data/guenther2007-piglet`` into
  a temporary directory; skipped if absent): ``--cv`` and ``--bootstrap 50`` each at most
  10 minutes.

    python benchmarks/bench_evidence.py [--only piglet|measured] [--piglet-bootstrap 20]
                                        [--measured-bootstrap 50] [--json FILE]
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PIGLET = ROOT / "datasets" / "piglet"
MEASURED_SRC = ROOT.parent / "shared" / "research-data" / "guenther2007-piglet"
TRUTH = "hatze/haeufle2014/haeufle2014"
TARGET_S = 600.0


def run_compare(path: Path, extra: list[str]) -> tuple[float, dict]:
    """Wall time and ranking JSON of ``musclebench compare PATH EXTRA --format json``."""
    args = [sys.executable, "-m", "musclebench", "compare", str(path), "--format", "json", *extra]
    t0 = time.perf_counter()
    proc = subprocess.run(args, capture_output=True, text=True, cwd=ROOT)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(f"compare {' '.join(extra)} failed ({proc.returncode}):\n"
                         f"{proc.stderr[-2000:]}")
    return wall, json.loads(proc.stdout)


def measured_dataset(dest: Path) -> Path | None:
    if not MEASURED_SRC.is_dir():
        return None
    out = dest / "measured"
    subprocess.run([sys.executable, "-m", "musclebench", "datasets", "import-digitized",
                    str(MEASURED_SRC), str(out)], check=True, capture_output=True, cwd=ROOT)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", choices=("piglet", "measured"))
    ap.add_argument("--piglet-bootstrap", type=int, default=20, metavar="N")
    ap.add_argument("--measured-bootstrap", type=int, default=50, metavar="N")
    ap.add_argument("--json", metavar="FILE")
    a = ap.parse_args(argv)
    print(f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f}")
    out: dict = {}
    with tempfile.TemporaryDirectory() as tmp:
        sets = []
        if a.only in (None, "piglet"):
            sets.append(("datasets/piglet", PIGLET, a.piglet_bootstrap))
        if a.only in (None, "measured"):
            m = measured_dataset(Path(tmp))
            if m is None:
                print(f"measured curves not found at {MEASURED_SRC}: skipped")
            else:
                sets.append(("measured piglet curves", m, a.measured_bootstrap))
        for label, path, n_boot in sets:
            print(f"\n== {label} " + "=" * max(0, 60 - len(label)))
            cv_s, cv = run_compare(path, ["--cv"])
            cv_rows = cv["cross_validation"]["ranking"]
            boot_s, boot = run_compare(path, ["--bootstrap", str(n_boot)])
            act = boot["bootstrap"]["frequencies"]["activation"]
            res = {"cv_s": cv_s, "cv_first": cv_rows[0]["combination"],
                   "cv_rmse_N": cv_rows[0]["cv_rmse_N"], "bootstrap_n": n_boot,
                   "bootstrap_s": boot_s, "bootstrap_activation": act,
                   "verdict": boot["verdict"]["sentences"]}
            out[label] = res
            print(f"{'':34}{'measured':>12}{'target':>10}")
            print(f"{'--cv wall time [s]':34}{cv_s:12.1f}{TARGET_S:10.0f}   "
                  f"{'OK' if cv_s <= TARGET_S else 'MISSED'}")
            print(f"{f'--bootstrap {n_boot} wall time [s]':34}{boot_s:12.1f}{TARGET_S:10.0f}   "
                  f"{'OK' if boot_s <= TARGET_S else 'MISSED'}")
            print(f"CV first: {res['cv_first']} (held-out RMSE {res['cv_rmse_N']:.4g} N)")
            print("bootstrap activation wins: "
                  + ", ".join(f"{k} {v:.2f}" for k, v in act.items()))
            if path == PIGLET:
                print(f"generating combination first in CV: "
                      f"{'OK' if res['cv_first'] == TRUTH else 'MISSED'}; generating activation "
                      f"bootstrap frequency >= 0.95: "
                      f"{'OK' if act.get('hatze', 0.0) >= 0.95 else 'MISSED'}")
            for s in res["verdict"]:
                print(f"  verdict: {s}")
    if a.json:
        Path(a.json).write_text(json.dumps(out, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
