"""Cost of the generated tangents (musclebench.kernel.autodiff) against their laws, compiled.

For every distinct law of the built-in sub-models and the core laws the kernel binds, one numba
loop calls the compiled law (as the kernel compiles it: ``jittable`` with
``numba.njit(inline="always")``) at N states spanning its branches, another calls its compiled
tangent at the same states, and the time per call of each (the best of the repeats: on a
shared machine the least disturbed one) is printed side by side with the ratio tangent/primal,
for two kinds of direction:

- *full*: every input and every parameter field has a non-zero tangent;
- *one field*: the tangent is zero everywhere except one parameter field (what the kernel's
  sensitivity equations pass per parameter direction), and the states' tangents are zero.

The compile time of the law and of its tangent (inlined into the loop) is printed too.

    python benchmarks/bench_autodiff.py [--quick] [--n N]
"""
from __future__ import annotations

import argparse
import gc
import inspect
import statistics
import sys
import time
from collections import namedtuple
from pathlib import Path

import numba
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import musclebench as mb  # noqa: E402
from musclebench.kernel.autodiff import GENERATOR_VERSION, tangent  # noqa: E402
from musclebench.kernel.laws import jittable, laws_of  # noqa: E402
from musclebench.model import elements  # noqa: E402
from musclebench.registry import get_registry  # noqa: E402


def record(model):
    fields = list(type(model).model_fields)
    return namedtuple(type(model).__name__, fields)(*[float(getattr(model, f)) for f in fields])


def laws():
    """(label, function, role, sub-model) of every distinct built-in law and core law."""
    reg = get_registry()
    out, seen = [], set()
    for role in ("activation", "eccentric", "series"):
        for name, sub in sorted(reg.submodels[role].items()):
            if not type(sub).__module__.startswith("musclebench_plugins."):
                continue
            for lname, f in laws_of(sub).items():
                if f is not None and id(f) not in seen:
                    seen.add(id(f))
                    out.append((f"{role}:{name}.{lname}", f, role, sub))
    for lname, f in elements.CORE_LAWS.items():
        out.append((f"core.{lname}", f, "core", None))
    return out


def states(f, role, sub, n, rng):
    """Arrays of the float arguments of ``f`` (one per argument; tuples: one per element) at n
    states spanning its branches, like the tests' points."""
    names = list(inspect.signature(f).parameters)
    ce = record(mb.combination("zajac", "haeufle2014", "haeufle2014").parameters("piglet").ce)
    arrays = {}
    for name in names:
        if name == "x":
            lo = 0.01 if sub.name == "hatze" else 0.02
            arrays[name] = rng.uniform(lo, 0.98, n)
        elif name == "sigma":
            arrays[name] = (np.arange(n) % 2).astype(float)
        elif name == "l_ce":
            arrays[name] = ce.l_opt * rng.uniform(0.4, 1.7, n)
        elif name == "l_see":
            arrays[name] = 0.045 * rng.choice([0.95, 1.1, 1.3], n) * rng.uniform(0.98, 1.02, n)
        elif name == "v":
            arrays[name] = rng.uniform(1e-3, 0.5, n)
        elif name in ("q", "fisom"):
            arrays[name] = rng.uniform(0.05, 1.0, n)
        elif name == "a_rel":
            arrays[name] = rng.uniform(0.02, 0.1, n)
        elif name == "b_rel":
            arrays[name] = rng.uniform(0.4, 1.0, n)
    return names, arrays


def parameters(role, sub):
    reg = get_registry()
    parts = {"activation": "zajac", "eccentric": "haeufle2014", "series": "haeufle2014"}
    if sub is not None:
        parts[role] = sub.name
    p = mb.combination(parts["activation"], parts["eccentric"], parts["series"]
                       ).parameters("piglet")
    del reg
    return record(p.ce), (record(p.group(role)) if role != "core" else None)


def _flat_sum(expr: str, value) -> str:
    if isinstance(value, tuple):
        return " + ".join(_flat_sum(f"{expr}[{i}]", v) for i, v in enumerate(value)) or "0.0"
    return expr


def make_loops(label, f, names, arrays, ce, p):
    """Numba loops over the states calling the compiled law, and its compiled tangent."""
    inline = numba.njit(inline="always")
    law = jittable(f, inline, {})
    jvp = jittable(tangent(f), inline, {})
    sample = {"x": (0.5,), "ce": ce, "p": p}
    call_args = []
    for name in names:
        if name == "x":
            call_args.append("(x[i],)")
        elif name in ("ce", "p"):
            call_args.append(name)
        else:
            call_args.append(f"{name}[i]")
    tangent_args = [f"({name}_d[i],)" if name == "x" else
                    (f"{name}_d" if name in ("ce", "p") else f"{name}_d[i]") for name in names]
    arrays_in = [n for n in names if n not in ("ce", "p")]
    sig = ", ".join(arrays_in + [n for n in names if n in ("ce", "p")])
    sig_d = ", ".join([f"{n}_d" for n in arrays_in] + [f"{n}_d" for n in names if n in ("ce", "p")])
    args0 = [sample.get(n, 0.5) if n not in ("ce", "p") else sample[n] for n in names]
    out0 = f(*args0)
    first = arrays_in[0] if arrays_in else None
    count = f"len({first})" if first else "n_calls"
    src = f"""
def loop_primal({sig}, n_calls, reps):
    s = 0.0
    for r in range(reps):
        for i in range({count}):
            out = law({", ".join(call_args)})
            s += {_flat_sum("out", out0)}
    return s


def loop_tangent({sig}, {sig_d}, n_calls, reps):
    s = 0.0
    for r in range(reps):
        for i in range({count}):
            out, out_d = jvp({", ".join(call_args + tangent_args)})
            s += {_flat_sum("out", out0)} + {_flat_sum("out_d", out0)}
    return s
"""
    ns = {"law": law, "jvp": jvp}
    exec(compile(src, f"<bench {label}>", "exec"), ns)  # noqa: S102
    return numba.njit(ns["loop_primal"]), numba.njit(ns["loop_tangent"]), arrays_in


def best_time(fn, args, repeats):
    gc.disable()
    try:
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            fn(*args)
            times.append(time.perf_counter() - t0)
        return min(times)
    finally:
        gc.enable()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repeats")
    ap.add_argument("--n", type=int, default=2000, help="states per loop")
    opts = ap.parse_args()
    repeats, reps = (5, 20) if opts.quick else (15, 50)
    rng = np.random.default_rng(1)
    print(f"musclebench {mb.__version__}, numba {numba.__version__}, {GENERATOR_VERSION}; "
          f"{opts.n} states x {reps} passes per timing, best of {repeats}")
    head = (f"{'law':<36} {'primal ns':>10} {'tangent ns':>11} {'ratio':>6} "
            f"{'1-field ns':>11} {'ratio':>6} {'compile s (law, tangent)':>26}")
    print(head)
    print("-" * len(head))
    ratios, ratios1 = [], []
    for label, f, role, sub in laws():
        names, arrays = states(f, role, sub, opts.n, rng)
        ce, p = parameters(role, sub)
        lp, lt, arrays_in = make_loops(label, f, names, arrays, ce, p)
        recs = [r for n, r in (("ce", ce), ("p", p)) if n in names]
        full_d = [rng.uniform(-1, 1, opts.n) * np.abs(arrays[n]) for n in arrays_in]
        full_rec = [type(r)(*[rng.uniform(-1, 1) * abs(v) for v in r]) for r in recs]
        one_d = [np.zeros(opts.n) for _ in arrays_in]
        one_rec = [type(r)(*[0.0] * len(r)) for r in recs]
        if one_rec:  # the first field of the last record (the sub-model's, or the core's)
            one_rec[-1] = type(one_rec[-1])(1.0, *one_rec[-1][1:])
        base = [arrays[n] for n in arrays_in] + recs
        t0 = time.perf_counter()
        lp(*base, opts.n, 1)
        c_law = time.perf_counter() - t0
        t0 = time.perf_counter()
        lt(*base, *full_d, *full_rec, opts.n, 1)
        c_tan = time.perf_counter() - t0
        calls = opts.n * reps
        tp = best_time(lp, base + [opts.n, reps], repeats) / calls * 1e9
        tt = best_time(lt, base + full_d + full_rec + [opts.n, reps], repeats) / calls * 1e9
        t1 = best_time(lt, base + one_d + one_rec + [opts.n, reps], repeats) / calls * 1e9
        ratios.append(tt / tp)
        ratios1.append(t1 / tp)
        print(f"{label:<36} {tp:>10.2f} {tt:>11.2f} {tt / tp:>6.2f} {t1:>11.2f} {t1 / tp:>6.2f} "
              f"{c_law:>12.2f}, {c_tan:>11.2f}")
    print("-" * len(head))
    print(f"tangent/primal: median {statistics.median(ratios):.2f} "
          f"(range {min(ratios):.2f}-{max(ratios):.2f}); one field: median "
          f"{statistics.median(ratios1):.2f} (range {min(ratios1):.2f}-{max(ratios1):.2f})")
    print("Note: laws of a few ns per call are dominated by the loop and the memory reads of "
          "the states; their ratios say little.")


if __name__ == "__main__":
    main()
