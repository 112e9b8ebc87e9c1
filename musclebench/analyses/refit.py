"""Refit in-memory trials with the comparison's fitter, from one given point.

The analyses that ask "what does the comparison's estimator return here?" — the verification of
an experiment design (:func:`musclebench.analyses.design.verify`, on simulated data) and the
model-based switching times of the EMD (:func:`musclebench.analyses.emd.fit_switching`, on a
dataset's trials) — fit trials that are already in memory, starting from given parameter
values rather than from a preset. They share :func:`refit_trials`, which only builds the
problem: the fit is :func:`musclebench.fit.optimise.fit_problem` on
:meth:`musclebench.fit.problem.FitProblem.from_trials` (docs/fitting.md), one start, points
weighted equally, each trial's switching times within the comparison's window of ±50 ms.
"""
from __future__ import annotations

from typing import Sequence

import numpy as np

from ..errors import SimulationError
from ..fit.optimise import FitResult, fit_problem
from ..fit.problem import FitProblem
from ..forward import TrialSetup
from ..model.combination import Combination, ModelParameters

__all__ = ["refit_trials"]


def refit_trials(comb: Combination, start: ModelParameters, trials: Sequence[TrialSetup],
                 data: Sequence[np.ndarray], names: Sequence[str], switching: bool = True,
                 max_nfev: int = 30, what: str = "refit") -> FitResult:
    """Fit ``names`` and, with ``switching``, each trial's t_on/t_off to ``data``.

    Parameters
    ----------
    comb, start
        The model and the values the fit starts from; parameters not in ``names`` stay at
        ``start``.
    trials
        One :class:`~musclebench.forward.TrialSetup` per trial (label, ℓ_MTC, sample times,
        nominal protocol); the fitted switching times are ``switch.<label>.t_on`` / ``.t_off``.
    data
        Forces [N] at each trial's sample times.
    max_nfev
        Evaluation budget of the single start.
    what
        Names the fit in the error message.

    Raises
    ------
    SimulationError
        If the fit fails (``"<what> failed: <message>"``).
    """
    problem = FitProblem.from_trials(comb, start, trials, data, names,
                                     switching="per-trial" if switching else "fixed",
                                     weighting="point")
    res = fit_problem(problem, starts=1, max_nfev=max_nfev)
    if not res.ok:
        raise SimulationError(f"{what} failed: {res.message}")
    return res
