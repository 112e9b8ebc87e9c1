"""Model-based switching times: fit a model, with each trial's t_on/t_off, to a dataset."""
from __future__ import annotations

from typing import Any, Optional, Sequence

import numpy as np

from ...errors import FitError, MusclebenchError
from ...forward import TrialSetup
from ...registry import combination
from ...simulate import Protocol
from .. import DEFAULT_COMBINATION, resolve_parameters
from ..sensitivity import default_parameters

__all__ = ["fit_switching"]


def fit_switching(dataset: Any, comb=None, params=None, names: Optional[Sequence[str]] = None,
                  max_nfev: int = 30, starts: int = 1, seed: int = 0,
                  fitter: str = "auto") -> dict[str, float]:
    """Model-based switching times: fit the model and each trial's t_on/t_off.

    Both ways are the comparison's fitter (:func:`musclebench.fit.optimise.fit_problem`):

    - ``fitter="project"`` (and ``"auto"`` when neither ``params`` nor ``names`` is given): a
      fit of the dataset as ``musclebench compare`` sets it up
      (:class:`~musclebench.fit.problem.FitProblem` of the dataset, per-trial switching,
      ``starts`` starts, the first at the preset, ``seed``);
    - ``fitter="local"`` (and ``"auto"`` or ``"project"`` when ``params`` or ``names`` is
      given): :func:`musclebench.analyses.refit.refit_trials` of ``names`` (default: the
      default fitted parameters not fixed by the dataset) from ``params`` (default: the
      dataset's preset and fixed values) and the nominal times, one start of ``max_nfev``
      evaluations, points weighted equally.

    Returns ``{<qualified name>: ..., "switch.<trial>.t_on": ..., "switch.<trial>.t_off": ...}``.
    """
    # the fit machinery (lmfit) is imported on use, so that importing the EMD analysis stays light
    from ...fit.optimise import fit_problem
    from ...fit.problem import FitProblem
    from ..refit import refit_trials

    comb = comb or combination(*DEFAULT_COMBINATION)
    if fitter not in ("auto", "local", "project"):
        raise MusclebenchError(f"unknown fitter {fitter!r} (auto, local, project)")
    if fitter != "local" and params is None and names is None:
        res = fit_problem(FitProblem(dataset, comb), starts=starts, seed=seed)
        if not res.ok:
            raise FitError(f"fit of {comb.name} failed: {res.message}")
        return dict(res.values)
    fixed = getattr(dataset, "fixed_parameters", None)
    if params is None:
        params = resolve_parameters(comb, getattr(dataset, "preset", None) or "piglet", None,
                                    fixed)
    names = list(names) if names is not None else [
        n for n in default_parameters(comb, "fitted") if n not in set(fixed or {})]
    trial_protocol = getattr(dataset, "trial_protocol", lambda _id: dataset.protocol)
    trials = list(dataset.trials)
    setups = []
    for t in trials:
        prot = trial_protocol(t.id)
        setups.append(TrialSetup(str(t.id), float(t.l_mtc), np.asarray(t.time, float),
                                 Protocol(prot.t_on, prot.t_off,
                                          max(prot.t_end, float(np.max(t.time))))))
    res = refit_trials(comb, params, setups, [np.asarray(t.force, float) for t in trials], names,
                       max_nfev=max_nfev, what=f"refit of {comb.name}")
    out = {n: res.values[n] for n in names}
    for s in setups:
        out[f"switch.{s.label}.t_on"] = res.values[f"switch.{s.label}.t_on"]
        out[f"switch.{s.label}.t_off"] = res.values[f"switch.{s.label}.t_off"]
    return out
