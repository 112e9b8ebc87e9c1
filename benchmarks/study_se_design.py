#!/usr/bin/env python
"""The S_e question of the seed study, worked through ``musclebench profile``: how well do the
standard ICE protocol and the experiment ``musclebench design`` recommends determine the
eccentric slope ratio S_e?

1. ``design`` (Fisher information, hatze/haeufle2014/haeufle2014 at the piglet preset,
   σ = 0.05 N at 1 kHz) picks eight ICEs that minimise the expected standard error of S_e.
2. Two synthetic datasets are simulated with the same model, noise and switching delays as
   ``datasets/piglet``: the standard experiment (the eight piglet lengths, stimulation
   0.1–1.1 s) and the recommended one (each ICE with its own protocol, ``[trial_protocols]``).
3. Each is fitted and S_e profiled exactly as ``musclebench profile DATASET --combination
   hatze/haeufle2014/haeufle2014 --parameter eccentric.S_e`` does.

Prints, side by side, the 95 % profile interval of S_e under each experiment, its half-width
relative to the truth, the ratio recommended/standard, and the ratio of expected standard
errors the design predicted. Seeded; about two minutes on two cores.

    python benchmarks/study_se_design.py [--seed 2016] [--datasets DIR] [--json FILE]
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

COMBINATION = "hatze/haeufle2014/haeufle2014"
TARGET = "eccentric.S_e"


def experiments():
    """The standard and the recommended experiment (``Candidate`` lists) and the design."""
    import musclebench as mb
    from musclebench.analyses.design import design, standard_design
    from musclebench.data.literature import fixed_parameters

    comb = mb.combination(*COMBINATION.split("/"))
    params = comb.parameters("piglet", fixed_parameters("piglet", COMBINATION))
    std = standard_design()  # the eight piglet lengths, 0.1/1.1/1.5 s
    return std, design(comb, params, target=TARGET, standard=std)


def dataset_of(name: str, experiment, seed: int):
    """A synthetic dataset of ``experiment`` (one trial per ICE, piglet noise and delays)."""
    from musclebench.data.literature import PIGLET_PROTOCOL, fixed_parameters
    from musclebench.data.synthetic import synthetic_dataset

    lengths, own = {}, {}
    for j, c in enumerate(experiment):
        tid = f"ice{j}"
        lengths[tid] = c.l_mtc
        prot = {"t_on": c.t_on, "t_off": c.t_off, "t_end": c.t_end}
        if prot != dict(PIGLET_PROTOCOL):
            own[tid] = prot
    meta = dict(name=name, description=f"synthetic {name} experiment for S_e", citation="none",
                provenance="benchmarks/study_se_design.py", species="pig", muscle="piglet MTC",
                fixed_parameters=fixed_parameters("piglet", COMBINATION))
    return synthetic_dataset(COMBINATION, lengths, meta, preset="piglet", seed=seed,
                             trial_protocols=own)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=2016, help="noise and delay seed")
    ap.add_argument("--jobs", type=int, default=None)
    ap.add_argument("--datasets", metavar="DIR", help="also write both datasets here")
    ap.add_argument("--json", metavar="FILE")
    args = ap.parse_args(argv)
    import os

    import musclebench as mb
    from musclebench.data.dataset import write_dataset
    from musclebench.profile_likelihood import profile

    jobs = args.jobs or os.cpu_count() or 1
    t0 = time.perf_counter()
    std, designed = experiments()
    print(f"design ({time.perf_counter() - t0:.1f} s): expected SE(S_e) standard "
          f"{designed.standard_se:.4f}, recommended {designed.greedy_se:.4f} "
          f"(ratio {designed.greedy_se / designed.standard_se:.2f})")
    comb = mb.combination(*COMBINATION.split("/"))
    out = {"combination": COMBINATION, "seed": args.seed,
           "expected_se": {"standard": designed.standard_se,
                           "recommended": designed.greedy_se}}
    truth = None
    for name, experiment in (("standard", std), ("recommended", designed.greedy)):
        ds = dataset_of(name, experiment, args.seed)
        if args.datasets:
            write_dataset(ds, Path(args.datasets) / name)
        truth = ds.truth.parameters[TARGET]
        t1 = time.perf_counter()
        res = profile(ds, comb, [TARGET], jobs=jobs)
        prof = res.profiles[TARGET]
        lo, hi = prof.interval
        half = (hi - lo) / 2 if lo is not None and hi is not None else None
        out[name] = {"trials": [f"{c.l_mtc * 1000:.0f} mm {c.t_on:g}-{c.t_off:g}/{c.t_end:g} s"
                                for c in experiment],
                     "estimate": prof.estimate, "interval": [lo, hi], "kind": prof.kind,
                     "half_width": half, "truth_inside": lo is not None and hi is not None
                     and lo <= truth <= hi, "seconds": time.perf_counter() - t1,
                     "fit_sse": res.fit.sse, "n_eff": res.fit.n_eff}
        print(f"{name:>11}: S_e {prof.estimate:.4f}, 95 % interval "
              f"[{lo if lo is None else format(lo, '.4f')}, "
              f"{hi if hi is None else format(hi, '.4f')}] ({prof.kind}), half-width "
              + (f"{half:.4f} = {100 * half / truth:.2f} % of the truth {truth:g}" if half
                 else "-") + f"; {out[name]['seconds']:.1f} s")
    hs, hr = out["standard"]["half_width"], out["recommended"]["half_width"]
    if hs and hr:
        out["ratio"] = hr / hs
        print(f"interval half-width recommended / standard: {hr / hs:.2f} "
              f"(the design's expected-SE ratio: "
              f"{designed.greedy_se / designed.standard_se:.2f})")
    print(f"total {time.perf_counter() - t0:.1f} s")
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
