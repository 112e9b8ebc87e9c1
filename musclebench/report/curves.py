"""Model curves for figures: a fitted combination (or a synthetic dataset's truth) simulated on a
dense time grid per trial.

The data's own sample times are too sparse for a figure of a digitised trial (straight
segments between the samples, the rise and the relaxation cut short), so the figures draw the
model on a dense grid instead: every ``DENSE_STEP`` or at least ``DENSE_POINTS`` points over the
trial's time range, together with the trial's own sample times (where the residuals are taken)
and its switching times (where the curve has a kink). The grid is simulated by the same forward
model as the fit (:class:`musclebench.forward.ForwardModel`, one step budget and tolerance),
at the fitted values of the same fit problem (:func:`musclebench.comparison.problem_for`),
switching times per trial included, so a dense curve passes through the fitted model forces at
the samples.

>>> curves = dense_curves(dataset, combination, ranking.settings, result)   # doctest: +SKIP
>>> curves[0].time.size, curves[0].protocol.t_on                             # doctest: +SKIP
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np

from ..errors import PluginError
from ..forward import ForwardModel, TrialSetup
from ..simulate import RTOL, Protocol

__all__ = ["TrialCurve", "DENSE_STEP", "DENSE_POINTS", "ZOOM", "dense_grid", "dense_curves",
           "truth_curves", "zoom_windows", "at_samples"]

#: Largest step of the dense grid [s] (1 ms) ...
DENSE_STEP = 1e-3
#: ... and its smallest number of points over a trial's time range.
DENSE_POINTS = 2000
#: Zoom windows [s] around a switching time: from ``ZOOM[0]`` before to ``ZOOM[1]`` after it
#: (the rise after t_on, the relaxation after t_off, where the sub-models differ most).
ZOOM = (0.020, 0.150)


@dataclass(frozen=True)
class TrialCurve:
    """A model curve of one trial: F_MTC [N] at ``time`` [s], simulated with ``protocol`` (the
    trial's fitted or true switching times)."""

    trial: str
    time: np.ndarray
    force: np.ndarray
    protocol: Protocol

    @property
    def n_points(self) -> int:
        return int(self.time.size)


def dense_grid(sample_times: Sequence[float], protocol: Protocol,
               step: float = DENSE_STEP, min_points: int = DENSE_POINTS) -> np.ndarray:
    """The dense grid of one trial: uniform over [first, last sample] with a step of at most
    ``step`` and at least ``min_points`` points, merged with the sample times themselves and the
    switching times of ``protocol`` that lie in that range (sorted, without duplicates)."""
    ts = np.asarray(sample_times, dtype=float)
    t0, t1 = float(ts[0]), float(ts[-1])
    if not t1 > t0:
        return ts.copy()
    n = max(int(min_points), int(math.ceil((t1 - t0) / float(step))) + 1)
    grid = np.linspace(t0, t1, n)
    switches = [t for t in (protocol.t_on, protocol.t_off) if t0 <= t <= t1]
    grid = np.unique(np.concatenate([grid, ts, np.asarray(switches, dtype=float)]))
    # a grid point within 1e-12 s of another would make the times not strictly increasing
    keep = np.concatenate([[True], np.diff(grid) > 1e-12])
    return grid[keep]


def _simulate(combination, params, trials: Sequence[TrialSetup], protocols: Sequence[Protocol],
              step: float, min_points: int, rtol: float = RTOL) -> list[TrialCurve]:
    """The one simulation of every dense curve: a forward model with nothing free, its trials
    on their dense grids with the given protocols (a trial sampled beyond its protocol's end is
    simulated up to its last sample, as the fit does)."""
    setups, out = [], []
    for t, prot in zip(trials, protocols):
        grid = dense_grid(t.times, prot, step, min_points)
        setups.append(TrialSetup(t.label, t.l_mtc, grid,
                                 Protocol(prot.t_on, prot.t_off, max(prot.t_end, float(grid[-1])))))
    forward = ForwardModel(combination, params, setups, [], rtol=rtol)
    x = np.empty(0)
    for i, s in enumerate(setups):
        out.append(TrialCurve(s.label, s.times, forward.trial_forces(x, i), protocols[i]))
    return out


def dense_curves(dataset, combination, settings, result, step: float = DENSE_STEP,
                 min_points: int = DENSE_POINTS) -> list[TrialCurve]:
    """The fitted combination (``result``, a :class:`~musclebench.fit.optimise.FitResult` of a
    comparison with ``settings``) on a dense grid per trial of ``dataset``, each with its
    fitted switching times (``curve.protocol``).

    The parameter vector is the fitted one of the comparison's own fit problem
    (:func:`musclebench.comparison.problem_for`), so the curves agree with the fitted model
    forces at the samples (:func:`musclebench.comparison.fitted_curves`).

    Raises
    ------
    MusclebenchError
        The simulation error of a trial that cannot be simulated.
    """
    from ..comparison import problem_for

    problem = problem_for(dataset, combination, settings)
    x = np.array([result.values[k] for k in problem.names], dtype=float)
    return _simulate(combination, problem.model_parameters(x), problem.trials,
                     problem.protocols(x), step, min_points, rtol=problem.forward.rtol)


def truth_curves(dataset, registry=None, step: float = DENSE_STEP,
                 min_points: int = DENSE_POINTS, combination=None
                 ) -> Optional[list[TrialCurve]]:
    """What generated a synthetic dataset, on the same dense grids: the ``[truth]`` combination
    at its recorded parameters, each trial with its recorded switching times
    (``truth.switching``; the trial's nominal protocol where none is recorded), at the recorded
    tolerance. ``None`` for a dataset without a truth. ``combination``: the truth's
    :class:`~musclebench.model.combination.Combination` if already built (else it is looked up
    by name in ``registry``, the installed plugins by default).

    Raises
    ------
    MusclebenchError
        The truth's combination is not installed, its parameters are invalid, or a trial cannot
        be simulated.
    """
    truth = getattr(dataset, "truth", None)
    if truth is None or not getattr(dataset, "synthetic", False):
        return None
    from ..registry import combination as _combination

    comb = combination
    if comb is None or comb.name != truth.combination:
        parts = truth.combination.split("/")
        if len(parts) != 3:
            raise PluginError(f"truth.combination {truth.combination!r}: expected "
                              "activation/eccentric/series")
        comb = _combination(*parts, registry=registry)
    params = comb.parameters(None, {k: v for k, v in truth.parameters.items()
                                    if k in comb.specs()})
    trials, protocols = [], []
    for t in dataset.trials:
        nominal = dataset.trial_protocol(t.id)
        sw = truth.switching.get(t.id)
        t_on, t_off = (sw.t_on, sw.t_off) if sw is not None else (nominal.t_on, nominal.t_off)
        trials.append(TrialSetup(t.id, t.l_mtc, np.asarray(t.time, float), nominal))
        protocols.append(Protocol(t_on, t_off, nominal.t_end))
    return _simulate(comb, params, trials, protocols, step, min_points,
                     rtol=float(truth.rtol or RTOL))


def zoom_windows(protocol: Protocol, t_range: Optional[tuple[float, float]] = None,
                 zoom: tuple[float, float] = ZOOM) -> dict[str, tuple[float, float]]:
    """``{"rise": (t_on − zoom[0], t_on + zoom[1]), "relaxation": (t_off − …, t_off + …)}``
    around the switching times of ``protocol``, clipped to ``t_range`` (first, last sample)."""
    out = {}
    for name, t in (("rise", protocol.t_on), ("relaxation", protocol.t_off)):
        lo, hi = t - zoom[0], t + zoom[1]
        if t_range is not None:
            lo, hi = max(lo, t_range[0]), min(hi, t_range[1])
        out[name] = (lo, hi)
    return out


def at_samples(curve: TrialCurve, times: Sequence[float]) -> np.ndarray:
    """The curve at ``times`` (linear interpolation; exact at the trial's own sample times,
    which are points of the dense grid)."""
    return np.interp(np.asarray(times, float), curve.time, curve.force)
