#!/usr/bin/env python
"""Benchmark of ``musclebench compare`` (issue 4): wall time, optimum quality, and the speed-up
over the same fit done the straightforward way.

Run from the repository root::

    python benchmarks/bench_compare.py            # full run (~10 min on 2 busy cores)
    python benchmarks/bench_compare.py --quick    # ~2-3 min: fewer combinations / evaluations
    python benchmarks/bench_compare.py --json out.json

What is measured (figure and baseline/target side by side):

1. ``musclebench compare datasets/piglet`` with default settings in a subprocess (all cores;
   ``--quick``: two combinations only) against the 60 s target.
2. For the best combination only, the same fit with ten times the default starts (same seed):
   is the default best SSE within 0.1 % of that search's?
3. On a reduced problem (one combination, two trials, one start from the preset, default
   switching-time parameters), musclebench's :func:`~musclebench.fit.optimise.fit_problem`
   (compiled kernel, structured Jacobian that re-simulates one trial per switching-time column)
   against the straightforward fit: lmfit ``least_squares`` on residuals from a plain
   ``solve_ivp`` simulation (the independent ``_baseline_solve_ivp.py``) and lmfit's own 2-point
   finite-difference Jacobian over every parameter and every trial. Same start, bounds, weights,
   tolerances and iteration budget (lmfit counts finite-difference calls against max_nfev, so
   the plain fit gets max_nfev x (free parameters + 1)). Speed ratio and both SSEs.
4. ``musclebench compare datasets/piglet --eccentric tanh`` (the example plugin, installed for
   the run) against ``--eccentric exponential``, in the same run: a third-party branch must be
   within 1.5x of the built-in it replaces.
5. Cold start: the default comparison in a fresh environment (empty kernel and numba caches)
   against the warm time of part 1 (target: at most 2x).
"""
from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

import lmfit
import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent

import musclebench as mb  # noqa: E402
from musclebench.comparison import compare  # noqa: E402
from musclebench.errors import MusclebenchError  # noqa: E402
from musclebench.fit.optimise import FTOL, GTOL, XTOL, fit_problem  # noqa: E402
from musclebench.fit.problem import FitProblem, lmfit_name  # noqa: E402
sys.path.insert(0, str(HERE))
from _baseline_solve_ivp import PIGLET, BaselineModel  # noqa: E402

TARGET_S = 60.0          # wall time of the default comparison on datasets/piglet
TARGET_SSE_RTOL = 1e-3   # default best SSE within 0.1 % of a 10x-starts search
DATASET = ROOT / "datasets" / "piglet"


def _hr(title: str) -> None:
    print(f"\n== {title} " + "=" * max(0, 74 - len(title)))


def default_comparison(quick: bool) -> dict:
    """Part 1: the CLI with default settings in a fresh interpreter."""
    args = [sys.executable, "-m", "musclebench", "compare", str(DATASET), "--format", "json"]
    if quick:
        args += ["--activation", "hatze,zajac", "--eccentric", "haeufle2014",
                 "--series", "haeufle2014"]
    t0 = time.perf_counter()
    proc = subprocess.run(args, capture_output=True, text=True, cwd=ROOT)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(f"compare failed ({proc.returncode}):\n{proc.stderr}")
    blob = json.loads(proc.stdout)
    rows = blob["ranking"]
    best = rows[0]
    fit = blob["fits"][best["combination"]]
    return {"wall_s": wall, "rows": rows, "best": best["combination"], "best_sse": best["sse"],
            "n_combinations": len(rows), "cores": multiprocessing.cpu_count(),
            "best_seconds": fit["seconds"], "settings": blob["provenance"]["settings"],
            "fit_seconds": {n: f["seconds"] for n, f in blob["fits"].items()}}


def tenfold_starts(best: str, default_sse: float, settings: dict) -> dict:
    """Part 2: the best combination again with 10x the default starts, same seed."""
    ds = mb.load_dataset(DATASET)
    comb = mb.combination(*best.split("/"))
    starts = 10 * int(settings["starts"])
    t0 = time.perf_counter()
    r = compare(ds, combos=[comb], starts=starts, seed=int(settings["seed"]),
                max_nfev=int(settings["max_nfev"]), window=tuple(settings["window"]))
    wall = time.perf_counter() - t0
    res = r.results[best]
    rel = (default_sse - res.sse) / res.sse
    return {"starts": starts, "sse": res.sse, "n_best": res.n_best, "wall_s": wall,
            "default_sse": default_sse, "rel_excess": rel, "within": rel <= TARGET_SSE_RTOL}


# -- part 3: the straightforward way -----------------------------------------------------------
class Plain:
    """Residuals from the plain solve_ivp simulation, for lmfit's own finite differences."""

    def __init__(self, problem: FitProblem):
        self.p = problem
        self.nfev = 0

    def _baseline(self, x: np.ndarray) -> BaselineModel:
        act = self.p.combination.activation.name
        values = dict(PIGLET)
        for name, v in self.p.model_parameters(x).flat().items():
            group, _, field = name.partition(".")
            key = f"{act}_{field}" if group == "activation" else field
            if key in values:
                values[key] = v
        return BaselineModel(*self.p.combination.key, params=values)

    def residual(self, params: lmfit.Parameters) -> np.ndarray:
        p = self.p
        x = np.array([params[lmfit_name(n)].value for n in p.names])
        self.nfev += 1
        try:
            model = self._baseline(x)
            protocols = p.protocols(x)
            out = []
            for i, trial in enumerate(p.trials):
                pr = protocols[i]
                f = model.simulate(trial.l_mtc, p.times[i], pr.t_on, pr.t_off, pr.t_end,
                                   rtol=1e-8)["F_MTC"]
                out.append(p.sqrt_w[i] * (f - p.data[i]))
            return np.concatenate(out)
        except (MusclebenchError, ArithmeticError, ValueError, RuntimeError):
            return p.penalty()


def straightforward(problem: FitProblem, max_nfev: int) -> tuple[float, float, int]:
    plain = Plain(problem)
    params = lmfit.Parameters()
    for q in problem.free:
        params.add(lmfit_name(q.name), value=q.value, min=q.lower, max=q.upper)
    # lmfit counts every call of the residual, finite-difference ones included, against
    # max_nfev; musclebench's Jacobian bypasses that counter. Same number of iterations:
    budget = max_nfev * (len(problem.free) + 1)
    t0 = time.perf_counter()
    res = lmfit.Minimizer(plain.residual, params).least_squares(
        max_nfev=budget, x_scale="jac", ftol=FTOL, xtol=XTOL, gtol=GTOL)
    wall = time.perf_counter() - t0
    r = res.residual
    return wall, float(r @ r), plain.nfev


def reduced_problem(quick: bool, max_nfev: int) -> dict:
    ds = mb.load_dataset(DATASET).subset(["h091", "h108"])
    comb = mb.combination("hatze", "haeufle2014", "haeufle2014")
    problem = FitProblem(ds, comb)
    fit_problem(problem, starts=1, max_nfev=2)  # warm the compiled kernel
    t0 = time.perf_counter()
    res = fit_problem(problem, starts=1, max_nfev=max_nfev)
    mb_wall = time.perf_counter() - t0
    plain_wall, plain_sse, plain_nfev = straightforward(problem, max_nfev)
    return {"combination": comb.name, "trials": list(ds.trial_ids), "n_points": ds.n_points,
            "n_free": len(problem.free), "max_nfev": max_nfev,
            "musclebench_s": mb_wall, "musclebench_sse": res.sse, "musclebench_nfev": res.nfev,
            "plain_s": plain_wall, "plain_sse": plain_sse, "plain_residual_calls": plain_nfev,
            "speedup": plain_wall / mb_wall}


def cli_compare(extra: list[str], env: dict | None = None) -> float:
    """Wall time of ``musclebench compare datasets/piglet EXTRA`` in a fresh interpreter."""
    args = [sys.executable, "-m", "musclebench", "compare", str(DATASET), "--format", "json",
            *extra]
    t0 = time.perf_counter()
    proc = subprocess.run(args, capture_output=True, text=True, cwd=ROOT,
                          env={**os.environ, **(env or {})})
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(f"compare {' '.join(extra)} failed ({proc.returncode}):\n{proc.stderr}")
    return wall


def plugin_vs_builtin() -> dict:
    """Part 4: the example tanh branch against the built-in exponential one, same run."""
    from bench_simulate import install_examples

    target = install_examples()
    env = {"PYTHONPATH": os.pathsep.join([target, os.environ.get("PYTHONPATH", "")])}
    out = {}
    for branch in ("tanh", "exponential", "tanh", "exponential"):  # warm both, then time both
        out[branch] = cli_compare(["--eccentric", branch], env)
    out["ratio"] = out["tanh"] / out["exponential"]
    return out


def cold_start(warm_s: float) -> dict:
    """Part 5: the default comparison with empty kernel and numba caches."""
    import tempfile

    cache = tempfile.mkdtemp(prefix="mb-cold-")
    env = {"MUSCLEBENCH_CACHE_DIR": cache, "NUMBA_CACHE_DIR": os.path.join(cache, "numba")}
    t0 = time.perf_counter()
    args = [sys.executable, "-m", "musclebench", "compare", str(DATASET), "--format", "json"]
    proc = subprocess.run(args, capture_output=True, text=True, cwd=ROOT, env={**os.environ, **env})
    wall = time.perf_counter() - t0
    said = "compiling" in proc.stderr
    return {"cold_s": wall, "warm_s": warm_s, "ratio": wall / warm_s, "announced": said,
            "returncode": proc.returncode}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true",
                    help="two combinations in part 1, a smaller evaluation budget in part 3")
    ap.add_argument("--json", metavar="FILE", help="also write every number to FILE")
    ap.add_argument("--skip-default", action="store_true", help="skip parts 1 and 2")
    a = ap.parse_args(argv)
    out: dict = {"machine": {"python": platform.python_version(), "cores": os.cpu_count(),
                             "platform": platform.platform(),
                             "load_avg": os.getloadavg()}, "quick": a.quick}
    print(f"musclebench {mb.__version__}, {os.cpu_count()} cores, load average "
          f"{os.getloadavg()[0]:.2f} (shared machine: timings are noisy)")

    if not a.skip_default:
        _hr("1. musclebench compare datasets/piglet (default settings)" +
            (" [--quick: 2 combinations]" if a.quick else ""))
        d = default_comparison(a.quick)
        out["default"] = d
        s = d["settings"]
        print(f"settings: starts {s['starts']}, seed {s['seed']}, max_nfev {s['max_nfev']}, "
              f"window {s['window']}, jobs {d['cores']}")
        print(f"{'':34}{'musclebench':>14}{'target':>10}")
        print(f"{'wall time [s]':34}{d['wall_s']:14.1f}{TARGET_S:10.0f}   "
              f"{'OK' if d['wall_s'] <= TARGET_S else 'MISSED'} ({d['n_combinations']} combinations)")
        print(f"{'sum of per-fit times [s]':34}{sum(d['fit_seconds'].values()):14.1f}")
        slow = sorted(d["fit_seconds"].items(), key=lambda kv: -kv[1])[:3]
        print("slowest fits: " + ", ".join(f"{n} {t:.1f} s" for n, t in slow))
        print(f"best: {d['best']}  SSE {d['best_sse']:.6f}")

        _hr("2. best combination with 10x the default starts (same seed)")
        t = tenfold_starts(d["best"], d["best_sse"], s)
        out["tenfold"] = t
        head = f"{t['starts']} starts"
        print(f"{'':34}{'default':>14}{head:>14}")
        print(f"{'best SSE':34}{t['default_sse']:14.6f}{t['sse']:14.6f}")
        print(f"default SSE - 10x SSE: {100 * t['rel_excess']:+.4f} % of the 10x SSE "
              f"(target <= {100 * TARGET_SSE_RTOL:.1f} %): {'OK' if t['within'] else 'MISSED'}; "
              f"{t['n_best']}/{t['starts']} starts reached the best; {t['wall_s']:.1f} s")

    _hr("3. reduced problem: musclebench vs the straightforward fit")
    r = reduced_problem(a.quick, max_nfev=15 if a.quick else 60)
    out["reduced"] = r
    print(f"{r['combination']}, trials {', '.join(r['trials'])} ({r['n_points']} points), "
          f"{r['n_free']} free parameters, 1 start, max_nfev {r['max_nfev']}")
    print(f"{'':34}{'musclebench':>14}{'plain lmfit':>14}")
    print(f"{'wall time [s]':34}{r['musclebench_s']:14.2f}{r['plain_s']:14.2f}")
    print(f"{'SSE [N^2]':34}{r['musclebench_sse']:14.6f}{r['plain_sse']:14.6f}")
    print(f"{'residual-vector evaluations':34}{r['musclebench_nfev']:14d}"
          f"{r['plain_residual_calls']:14d}")
    print(f"speed-up: {r['speedup']:.1f}x")
    _hr("4. compare --eccentric tanh (example plugin) vs --eccentric exponential (built-in)")
    pv = plugin_vs_builtin()
    out["plugin_vs_builtin"] = pv
    print(f"{'':34}{'tanh':>14}{'exponential':>14}")
    print(f"{'wall time [s]':34}{pv['tanh']:14.1f}{pv['exponential']:14.1f}   ratio "
          f"{pv['ratio']:.2f} (target <= 1.5: {'OK' if pv['ratio'] <= 1.5 else 'MISSED'})")

    if not a.skip_default:
        _hr("5. cold start: default comparison with empty kernel caches")
        cs = cold_start(out["default"]["wall_s"])
        out["cold_start"] = cs
        print(f"{'':34}{'cold':>14}{'warm':>14}")
        print(f"{'wall time [s]':34}{cs['cold_s']:14.1f}{cs['warm_s']:14.1f}   ratio "
              f"{cs['ratio']:.2f} (target <= 2: {'OK' if cs['ratio'] <= 2 else 'MISSED'}); "
              f"'compiling' announced on stderr: {cs['announced']}")
    if a.json:
        Path(a.json).write_text(json.dumps(out, indent=2, default=float) + "\n")
        print(f"\nwrote {a.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
