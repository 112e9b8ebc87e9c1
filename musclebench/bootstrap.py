"""A bootstrap of the verdict: how often each sub-model wins on data like these.

The best combination of a ranking by its criterion (:attr:`musclebench.comparison.Ranking.best`:
lowest AIC_eff) is taken as the data-generating process: its model curves plus its residuals,
resampled per trial in circular blocks so that their autocorrelation is kept, make each
replicate dataset. The leading combinations are refitted to
every replicate with the comparison's settings (each replicate has its own seed; ``BOOT_STARTS``
starts, the first from the combination's optimum on the original data), the winner of
each replicate is the combination with the lowest residual-corrected AIC (as in the ranking),
and the frequencies with which each sub-model of each role wins are the bootstrap's answer: a
verdict that a resample overturns often is not one to publish.

Block length per trial: 2 (1 + ρ)/(1 − ρ) samples (twice the integrated autocorrelation time
of an AR(1) process with the residuals' lag-1 autocorrelation ρ, clipped to [0, 0.99]), at
least 1 and at most half the trial. Randomness: ``numpy.random.default_rng([seed, r])`` for
replicate r, so results do not depend on the number of workers or on which replicates run.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Callable, Optional, Sequence

import numpy as np

from .comparison import Ranking, fit_combination, fit_fingerprint, fitted_curves, rank_rows
from .data.dataset import Dataset, Trial
from .errors import FitError
from .files import digest, safe_filename
from .resumable import run_resumable
from .fit import criteria
from .fit.optimise import FitResult
from .model.combination import Combination
from .verdict import ROLES

__all__ = ["BootstrapResult", "block_resample", "replicate_datasets", "leading",
           "refit_replicates", "winner", "bootstrap"]


@dataclass
class BootstrapResult:
    """Winners of the bootstrap replicates."""

    dataset_name: str
    generating: str                  # the combination whose curves + residuals were resampled
    combinations: list[str]          # the combinations refitted to every replicate
    seed: int
    winners: list[Optional[str]] = field(default_factory=list)  # per replicate (None: failed)
    failures: list[str] = field(default_factory=list)

    @classmethod
    def failed(cls, dataset_name: str, n: int, seed: int, reason: str) -> "BootstrapResult":
        """A bootstrap that could not run (e.g. no combination was fitted): ``n`` replicates,
        none won, ``reason`` its failure; so a verdict with it decides no role."""
        if not reason.startswith("bootstrap"):
            reason = f"bootstrap: {reason}"
        return cls(dataset_name, "", [], int(seed), [None] * int(n), [reason])

    @property
    def n(self) -> int:
        return len(self.winners)

    def frequencies(self, role: Optional[str] = None) -> dict[str, float]:
        """Fraction of the successful replicates each combination (or, with ``role``, each
        sub-model of that role) won."""
        won = [w for w in self.winners if w is not None]
        if not won:
            return {}
        keys = won if role is None else [w.split("/")[ROLES.index(role)] for w in won]
        counts: dict[str, int] = {}
        for k in keys:
            counts[k] = counts.get(k, 0) + 1
        return {k: c / len(won) for k, c in sorted(counts.items(), key=lambda kv: (-kv[1], kv[0]))}

    def to_dict(self) -> dict[str, Any]:
        return {"analysis": "residual block bootstrap of the verdict",
                "dataset": self.dataset_name, "generating": self.generating,
                "combinations": self.combinations, "seed": self.seed, "replicates": self.n,
                "failed_replicates": sum(w is None for w in self.winners),
                "winners": self.winners,
                "frequencies": {"combination": self.frequencies(),
                                **{r: self.frequencies(r) for r in ROLES}},
                "failures": self.failures}


def block_resample(e: np.ndarray, rng: np.random.Generator, block: int) -> np.ndarray:
    """Circular block bootstrap of the series ``e`` with blocks of ``block`` samples."""
    n = e.size
    starts = rng.integers(0, n, size=math.ceil(n / block))
    idx = (starts[:, None] + np.arange(block)[None, :]).ravel()[:n] % n
    return e[idx]


def _block_length(e: np.ndarray) -> int:
    rho = criteria.lag1_autocorrelation(e)
    rho = 0.0 if not math.isfinite(rho) else min(max(rho, 0.0), 0.99)
    return int(min(max(1, round(2 * (1 + rho) / (1 - rho))), max(1, e.size // 2)))


def replicate_datasets(dataset, curves: Sequence[np.ndarray], n: int, seed: int,
                       residuals: Optional[Sequence[np.ndarray]] = None,
                       stream: Optional[int] = None) -> list[Dataset]:
    """``n`` replicates of ``dataset``: ``curves`` (one model force array per trial) plus the
    block-resampled residuals (default: data − curve). Replicate r draws from
    ``default_rng([seed, r])``, or ``default_rng([seed, stream, r])`` with a ``stream``."""
    resid = list(residuals) if residuals is not None else \
        [np.asarray(trial.force, float) - curve for trial, curve in zip(dataset.trials, curves)]
    blocks = [_block_length(residual) for residual in resid]
    out = []
    for r in range(n):
        rng = np.random.default_rng([int(seed), r] if stream is None
                                    else [int(seed), int(stream), r])
        trials = tuple(Trial(trial.id, trial.l_mtc, np.array(trial.time),
                             curve + block_resample(residual, rng, block))
                       for trial, curve, residual, block in zip(dataset.trials, curves, resid,
                                                                blocks))
        out.append(Dataset(None, dataset.metadata, trials))
    return out


def leading(ranking: Ranking, top: int = 3) -> list[str]:
    """The combinations a bootstrap refits: the ``top`` best in the ranking's order (corrected
    AIC), plus the best combination of every sub-model of every role that is not among them
    (so that each alternative can win a replicate)."""
    ok = [r for r in ranking.rows if r["status"] == "ok"]
    chosen = [r["combination"] for r in ok[:top]]
    for role in ROLES:
        seen = {c.split("/")[ROLES.index(role)] for c in chosen}
        for r in ok:
            if r[role] not in seen:
                chosen.append(r["combination"])
                seen.add(r[role])
    return chosen


def winner(results: Sequence[FitResult]) -> Optional[str]:
    """The first of ``results`` in the order of a ranking (lowest corrected AIC, the naive one
    where no N_eff is known: :func:`~musclebench.comparison.rank_rows`); ``None`` if no fit
    succeeded."""
    rows = [r for r in rank_rows(list(results)) if r["status"] == "ok"]
    return rows[0]["combination"] if rows else None


#: Starts of each bootstrap refit: start 0 from the combination's optimum on the original data
#: (each replicate is a perturbation of those data), the others seeded as in a comparison.
BOOT_STARTS = 2


def refit_replicates(replicates: Sequence[Dataset], seeds: Sequence[int], names: Sequence[str],
                     by_name: dict[str, Combination], ranking: Ranking, starts: int,
                     jobs: int = 1, scheduler: Optional[str] = None,
                     progress: Optional[Callable[[int, int, Any], None]] = None,
                     fit_timeout: Optional[float] = None, isolate: bool = False,
                     directory: Optional[Path] = None, resume: bool = False,
                     labels: Optional[Sequence[str]] = None) -> list[list[FitResult]]:
    """Refit the combinations ``names`` to every replicate dataset (replicate r with seed
    ``seeds[r]``) with ``ranking``'s settings and ``starts`` starts, start 0 from each
    combination's optimum in ``ranking``; one task per fit on the comparison's executors.
    Returns the fits of each replicate, in the order of ``names``; a lost task is a failed fit
    with the reason. With ``directory`` every finished refit is saved there
    (``<label>.<combination>.json``, ``labels[r]`` naming replicate r) with a fingerprint of
    the replicate's data, settings, start and code, and ``resume=True`` reuses those that
    match (:mod:`musclebench.resumable`)."""
    labels = list(labels) if labels is not None else [str(r) for r in range(len(replicates))]
    settings_of = [replace(ranking.settings, seed=int(s), starts=int(starts),
                           max_starts=int(starts)) for s in seeds]
    hashes: dict[int, str] = {}

    def fingerprint(key: tuple[int, str]) -> str:
        r, name = key
        if r not in hashes:
            hashes[r] = replicates[r].sha256()
        parts = [fit_fingerprint(hashes[r], by_name[name], settings_of[r]), "refit",
                 sorted(ranking.results[name].values.items())]
        return digest(parts)

    def lost(key: tuple[int, str], reason: str) -> FitResult:
        c = by_name[key[1]]
        return FitResult(c.name, c.key, "failed", message=reason)

    keys = [(r, name) for r in range(len(replicates)) for name in names]
    results = run_resumable(
        keys, lambda k: (fit_combination, (replicates[k[0]], by_name[k[1]], settings_of[k[0]],
                                           ranking.results[k[1]].values)),
        directory=directory, filename=lambda k: f"{safe_filename(labels[k[0]])}."
                                                f"{safe_filename(k[1])}.json",
        fingerprint=fingerprint, to_dict=lambda res: res.to_dict(),
        from_dict=FitResult.from_dict, lost=lost, keep=lambda res: res.ok, resume=resume,
        progress=progress, jobs=jobs, scheduler=scheduler, timeout=fit_timeout,
        isolate=isolate)
    per_rep: list[list[FitResult]] = [[] for _ in replicates]
    for (r, _), res in results.items():
        per_rep[r].append(res)
    return per_rep


def bootstrap(dataset, ranking: Ranking, combos: Sequence[Combination], n: int = 50,
              seed: int = 0, top: int = 3, starts: int = BOOT_STARTS, jobs: int = 1,
              scheduler: Optional[str] = None,
              progress: Optional[Callable[[int, int, Any], None]] = None,
              fit_timeout: Optional[float] = None, isolate: bool = False) -> BootstrapResult:
    """Bootstrap the verdict of ``ranking`` (module docstring) with ``n`` replicates.

    ``combos`` are the combinations of the ranking (their objects); the leading ones
    (:func:`leading`) are refitted to every replicate, each fit a task on the comparison's
    executors, with ``starts`` starts: start 0 from the combination's optimum on the original
    data, the others seeded as in a comparison.
    """
    if n < 1:
        raise FitError(f"--bootstrap must be at least 1, got {n}")
    gen = ranking.best
    if gen is None:
        raise FitError("bootstrap: no combination was fitted")
    by_name = {c.name: c for c in combos}
    curves = fitted_curves(dataset, by_name[gen.combination], ranking.settings, gen)
    names = [c for c in leading(ranking, top) if c in by_name]
    reps = replicate_datasets(dataset, curves, n, seed)
    seeds = [int(ranking.settings.seed) + 7919 * (r + 1) for r in range(n)]
    per_rep = refit_replicates(reps, seeds, names, by_name, ranking, starts, jobs=jobs,
                               scheduler=scheduler, progress=progress, fit_timeout=fit_timeout,
                               isolate=isolate)
    out = BootstrapResult(dataset.name, gen.combination, names, int(seed))
    out.failures = [f"replicate {r}: {res.message}" for r, rs in enumerate(per_rep)
                    for res in rs if not res.ok]
    out.winners = [winner(rs) for rs in per_rep]
    return out
