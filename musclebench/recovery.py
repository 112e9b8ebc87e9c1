"""Model recovery: which combinations an experiment can tell apart.

For each generating combination g of a ranking (every successfully fitted one, or those named),
replicate datasets are made from g's fitted model curves plus the data's residuals — those of
the best-fitting combination (lowest SSE), the best estimate of the experiment's noise —
resampled per trial in circular blocks so that their level and autocorrelation are kept
(:func:`musclebench.bootstrap.replicate_datasets`). The residuals of a misfitting g would carry
its model error, which is not noise. Every combination is refitted to every
replicate with the comparison's settings (``starts`` starts, default 1: from the combination's
optimum on the original data), and the winner of each replicate is the combination with the
lowest residual-corrected AIC, as in the ranking. The confusion matrix counts, for each g,
how often each combination won: a protocol recovers g when g wins its own replicates; where
another combination wins them, the data cannot tell the two apart.

Randomness: replicate r of generator g draws from ``default_rng([seed, 1000 + j, r])`` for the
j-th generator, so the result does not depend on the number of workers.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Optional, Sequence

import numpy as np

from .bootstrap import refit_replicates, replicate_datasets, winner
from .comparison import Ranking, fitted_curves
from .errors import FitError
from .model.combination import Combination

__all__ = ["RecoveryResult", "recover", "check_generators", "RECOVERED"]

#: Starts of every refit: start 0 from the combination's optimum on the original data. One
#: suffices (benchmarks/README.md, "recover": the same confusion matrix as with two, at half
#: the time).
RECOVERY_STARTS = 1
#: A generating combination counts as recovered when it wins at least this fraction of its
#: replicates.
RECOVERED = 0.95


@dataclass
class RecoveryResult:
    """Winners of the replicates of every generating combination."""

    dataset_name: str
    generators: list[str]
    combinations: list[str]
    replicates: int
    seed: int
    winners: dict[str, list[Optional[str]]] = field(default_factory=dict)
    failures: list[str] = field(default_factory=list)

    def matrix(self) -> np.ndarray:
        """Counts: row = generating combination, column = winner (order of ``combinations``)."""
        m = np.zeros((len(self.generators), len(self.combinations)), dtype=int)
        col = {c: j for j, c in enumerate(self.combinations)}
        for i, g in enumerate(self.generators):
            for w in self.winners.get(g, []):
                if w is not None:
                    m[i, col[w]] += 1
        return m

    def recovered(self, g: str) -> Optional[float]:
        """Fraction of g's successful replicates that g won (``None``: none succeeded)."""
        won = [w for w in self.winners.get(g, []) if w is not None]
        return sum(w == g for w in won) / len(won) if won else None

    def confused(self) -> dict[str, list[str]]:
        """For every generator not recovered: the combinations that won its replicates."""
        out = {}
        for g in self.generators:
            frac = self.recovered(g)
            if frac is None or frac < RECOVERED:
                out[g] = sorted({w for w in self.winners.get(g, []) if w is not None and w != g})
        return out

    def rows(self) -> list[dict[str, Any]]:
        rows = []
        for g in self.generators:
            won = [w for w in self.winners.get(g, []) if w is not None]
            frac = self.recovered(g)
            rows.append({"generating": g, "replicates": len(self.winners.get(g, [])),
                         "failed": sum(w is None for w in self.winners.get(g, [])),
                         "recovered": frac,
                         "decided": frac is not None and frac >= RECOVERED,
                         "winners": "; ".join(f"{c} {won.count(c)}" for c in sorted(set(won)))})
        return rows

    def sentences(self) -> list[str]:
        ok = [g for g in self.generators if g not in self.confused()]
        out = [f"recovered (wins ≥ {RECOVERED:g} of its replicates): "
               + (", ".join(ok) if ok else "none")]
        for g, others in self.confused().items():
            out.append(f"not recovered: {g}" + (f" (its replicates won by {', '.join(others)})"
                                                 if others else " (no replicate could be fitted)"))
        return out

    def to_dict(self) -> dict[str, Any]:
        return {"analysis": "model recovery", "dataset": self.dataset_name,
                "generators": self.generators, "combinations": self.combinations,
                "replicates": self.replicates, "seed": self.seed,
                "recovered_at": RECOVERED, "matrix": self.matrix().tolist(),
                "rows": self.rows(), "sentences": self.sentences(),
                "winners": self.winners, "failures": self.failures}


def check_generators(generators: Optional[Sequence[str]],
                     combos: Sequence[Combination]) -> None:
    """Refuse generating combinations that are not among ``combos`` (what the comparison
    fits), before anything is fitted.

    Raises
    ------
    FitError
        Naming the unknown ones and the combinations available.
    """
    names = [c.name for c in combos]
    bad = [g for g in generators or () if g not in names]
    if bad:
        hint = "" if all(g.count("/") == 2 for g in bad) else \
            " (a generator is ACTIVATION/ECCENTRIC/SERIES)"
        raise FitError(f"--generator: {', '.join(bad)} not among the compared combinations"
                       f"{hint} (compared: {', '.join(names)}; choose them with "
                       "--activation/--eccentric/--series)")


def recover(dataset, ranking: Ranking, combos: Sequence[Combination], replicates: int = 1,
            seed: int = 0, generators: Optional[Sequence[str]] = None,
            starts: int = RECOVERY_STARTS, jobs: int = 1, scheduler: Optional[str] = None,
            progress: Optional[Callable[[int, int, Any], None]] = None,
            fit_timeout: Optional[float] = None, isolate: bool = False,
            output: Optional[str | Path] = None, resume: bool = False) -> RecoveryResult:
    """Model recovery for ``ranking`` (module docstring).

    Parameters
    ----------
    dataset, ranking, combos
        The data, their comparison and its combination objects.
    replicates
        Replicate datasets per generating combination.
    generators
        The generating combinations (default: every successfully fitted one).
    starts
        Starts of every refit (start 0 from the combination's optimum on the data).
    jobs, scheduler, progress, fit_timeout, isolate
        As for :func:`musclebench.comparison.compare`; every refit is one task.
    output, resume
        Directory where every finished refit is saved (``recovery/``, with a fingerprint of
        its replicate, settings, start and code); ``resume=True`` reuses those that match, so
        an interrupted recovery runs only the refits it had not finished.
    """
    if replicates < 1:
        raise FitError(f"--replicates must be at least 1, got {replicates}")
    check_generators(generators, combos)
    by_name = {c.name: c for c in combos}
    fitted = [n for n, r in ranking.results.items() if r.ok and n in by_name]
    if not fitted:
        raise FitError("recover: no combination was fitted")
    gens = list(generators) if generators else fitted
    bad = [g for g in gens if g not in fitted]
    if bad:
        raise FitError(f"--generator: {', '.join(bad)} not fitted successfully in this "
                       f"comparison (fitted: {', '.join(fitted)})")

    def curves_of(name: str) -> list[np.ndarray]:
        return fitted_curves(dataset, by_name[name], ranking.settings, ranking.results[name])

    best = min(fitted, key=lambda n: (ranking.results[n].sse, n))
    noise = [np.asarray(t.force, float) - c for t, c in zip(dataset.trials, curves_of(best))]
    reps, seeds, owner, labels = [], [], [], []
    for j, g in enumerate(gens):
        reps += replicate_datasets(dataset, curves_of(g), replicates, seed, residuals=noise,
                                   stream=1000 + j)
        seeds += [int(ranking.settings.seed) + 7919 * (r + 1) + 104729 * j
                  for r in range(replicates)]
        owner += [g] * replicates
        labels += [f"{g}.{r}" for r in range(replicates)]
    per_rep = refit_replicates(reps, seeds, fitted, by_name, ranking, starts, jobs=jobs,
                               scheduler=scheduler, progress=progress, fit_timeout=fit_timeout,
                               isolate=isolate, labels=labels, resume=resume,
                               directory=Path(output) / "recovery" if output is not None
                               else None)
    out = RecoveryResult(dataset.name, gens, fitted, int(replicates), int(seed))
    out.winners = {g: [] for g in gens}
    for i, (g, fits) in enumerate(zip(owner, per_rep)):
        out.winners[g].append(winner(fits))
        out.failures += [f"{g} replicate {i % replicates}: {res.message}" for res in fits
                         if not res.ok]
    return out
