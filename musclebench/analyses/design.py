"""Design of isometric experiments that carry most information about one parameter.

A candidate ICE is a protocol (ℓ_MTC, t_on, t_off, t_end): the simulator supports one on/off
pulse per ICE. An experiment is a set of ICEs (by default as many as the standard piglet
protocol: eight). For Gaussian force noise of sd σ, independent between samples (sampling
interval ``dt``), the Fisher information of the log-parameters θ = ln p is JᵀJ/σ², with
J = ∂F/∂θ at the samples (central differences, :func:`~musclebench.analyses.sensitivity.force_jacobian`).
Each ICE has its own switching times as nuisance parameters (per-trial switching, as in the
fits); they are eliminated ICE by ICE with the Schur complement, so the information of an
experiment is the sum of the reduced information matrices of its ICEs. The expected standard
error of the target is SE(p) = p·sqrt((I⁻¹)_pp) (delta method on ln p), with every other listed
parameter as nuisance.

Search: (a) every candidate repeated ``n_trials`` times, ranked by SE; (b) a greedy sequential
design that adds, ``n_trials`` times, the candidate that lowers SE(target) most (repeats
allowed; a small ridge keeps the first, under-determined steps finite). The standard protocol
(eight piglet lengths, 0.1/1.1/1.5 s) is the reference.

:func:`verify` checks the prediction: it simulates noisy data (seeded) under two experiments and
refits the target and the nuisance parameters (and per-trial switching times) with the fitter of
the comparisons from the truth (:mod:`musclebench.analyses.refit`), several times, and reports
the empirical sd.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping, Optional, Sequence

import numpy as np

from ..errors import MusclebenchError, SimulationError
from ..model.combination import Combination, ModelParameters
from ..forward import TrialSetup, forces_at
from ..simulate import Protocol
from .refit import refit_trials
from .sensitivity import force_jacobian

__all__ = ["Candidate", "CandidateInfo", "DesignResult", "candidate_grid", "candidate_info",
           "expected_se", "design", "standard_design", "verify", "refit"]


@dataclass(frozen=True)
class Candidate:
    """One candidate ICE."""

    l_mtc: float
    t_on: float
    t_off: float
    t_end: float

    @property
    def protocol(self) -> Protocol:
        return Protocol(self.t_on, self.t_off, self.t_end)

    def as_dict(self) -> dict[str, float]:
        return {"l_mtc": self.l_mtc, "t_on": self.t_on, "t_off": self.t_off,
                "t_end": self.t_end, "duration": self.t_off - self.t_on}

    def label(self) -> str:
        return (f"L{self.l_mtc * 1e3:.1f} on {self.t_on:g} off {self.t_off:g} "
                f"end {self.t_end:g}")


@dataclass
class CandidateInfo:
    """Reduced Fisher information of one ICE (switching times eliminated), σ = 1."""

    candidate: Candidate
    info: Optional[np.ndarray]
    error: Optional[str] = None


def standard_design(lengths: Sequence[float] = None, protocol: Protocol = Protocol()
                    ) -> list[Candidate]:
    """The standard protocol: one ICE per length (eight piglet lengths), 0.1/1.1/1.5 s."""
    from . import PIGLET_LENGTHS

    return [Candidate(float(l), protocol.t_on, protocol.t_off, protocol.t_end)
            for l in (lengths or PIGLET_LENGTHS)]


def candidate_grid(lengths: Optional[Sequence[float]] = None,
                   durations: Sequence[float] = (0.05, 0.1, 0.2, 0.4, 1.0),
                   tails: Sequence[float] = (0.2, 0.4), t_on: float = 0.1) -> list[Candidate]:
    """Candidate ICEs: lengths × stimulation durations × relaxation tails (t_end − t_off).

    Default lengths: 50 to 72 mm in 2 mm steps (the piglet range 52.3–67.7 mm and beyond,
    0.81–1.17 × the reference length 61.5 mm).
    """
    if lengths is None:
        lengths = np.round(np.arange(0.050, 0.0721, 0.002), 6)
    out = []
    for l in lengths:
        for d in durations:
            for tail in tails:
                out.append(Candidate(float(l), t_on, round(t_on + d, 9),
                                     round(t_on + d + tail, 9)))
    return out


def candidate_info(comb: Combination, params: ModelParameters, cand: Candidate,
                   names: Sequence[str], dt: float = 1e-3, switching: bool = True,
                   rel_step: float = 1e-3) -> CandidateInfo:
    """Reduced information matrix (σ = 1) of one candidate over the log-parameters ``names``."""
    prot = cand.protocol
    times = prot.times(dt)
    try:
        _, J, _ = force_jacobian(comb, params, cand.l_mtc, prot, times, names, rel_step,
                                 switching=switching)
    except SimulationError as exc:
        return CandidateInfo(cand, None, str(exc))
    k = len(names)
    A = J[:, :k]
    info = A.T @ A
    if switching:
        W = J[:, k:]
        WW = W.T @ W
        info = info - A.T @ W @ np.linalg.solve(WW, W.T @ A)
    return CandidateInfo(cand, 0.5 * (info + info.T))


def expected_se(info: np.ndarray, index: int, value: float, sigma: float) -> float:
    """σ·p·sqrt((I⁻¹)_ii) for information ``info`` computed with σ = 1 (inf if singular)."""
    try:
        cov = np.linalg.inv(info)
    except np.linalg.LinAlgError:
        return math.inf
    v = cov[index, index]
    if not (math.isfinite(v) and v > 0):
        return math.inf
    # guard against numerically singular matrices
    if np.linalg.cond(info) > 1e14:
        return math.inf
    return float(sigma * abs(value) * math.sqrt(v))


@dataclass
class DesignResult:
    """Outcome of the design search."""

    combination: str
    target: str
    nuisance: list[str]
    sigma: float
    dt: float
    n_trials: int
    standard: list[Candidate]
    standard_se: float
    ranked: list[tuple[Candidate, float]]
    greedy: list[Candidate]
    greedy_se: float
    greedy_path: list[float]
    value: float
    switching: bool = True
    failures: list[tuple[Candidate, str]] = field(default_factory=list)
    verification: Optional[dict[str, Any]] = None

    def rows(self, top: int = 10) -> list[dict[str, Any]]:
        """The standard experiment, the greedy design and the top single-protocol designs."""
        rows = [{"design": "standard (8 lengths, 0.1/1.1/1.5 s)", "protocols":
                 _describe(self.standard), "expected_se": self.standard_se,
                 "se_ratio": 1.0}]
        rows.append({"design": f"greedy ({self.n_trials} ICEs)",
                     "protocols": _describe(self.greedy), "expected_se": self.greedy_se,
                     "se_ratio": self.greedy_se / self.standard_se})
        for i, (cand, se) in enumerate(self.ranked[:top], 1):
            rows.append({"design": f"#{i}: {self.n_trials} x one protocol",
                         "protocols": cand.label(), "expected_se": se,
                         "se_ratio": se / self.standard_se})
        return rows

    def to_dict(self, top: int = 10) -> dict[str, Any]:
        return {
            "analysis": "design",
            "combination": self.combination,
            "target": self.target,
            "value": self.value,
            "nuisance": self.nuisance,
            "per_trial_switching_nuisance": self.switching,
            "noise_sd": self.sigma,
            "dt": self.dt,
            "n_trials": self.n_trials,
            "standard": {"protocols": [c.as_dict() for c in self.standard],
                         "expected_se": self.standard_se},
            "greedy": {"protocols": [c.as_dict() for c in self.greedy],
                       "expected_se": self.greedy_se, "se_after_each_step": self.greedy_path},
            "top": [{"protocol": cand.as_dict(), "expected_se": se}
                    for cand, se in self.ranked[:top]],
            "failures": [{"protocol": cand.as_dict(), "error": error}
                         for cand, error in self.failures],
            "verification": self.verification,
        }

    def figure(self):
        """Expected SE of the single-protocol designs over length, one line per duration."""
        import matplotlib
        matplotlib.use("Agg", force=False)
        from matplotlib.figure import Figure

        fig = Figure(figsize=(6, 3.6), constrained_layout=True)
        ax = fig.subplots()
        groups: dict[tuple[float, float], list[tuple[float, float]]] = {}
        for cand, se in self.ranked:
            groups.setdefault((round(cand.t_off - cand.t_on, 6), round(cand.t_end - cand.t_off, 6)),
                              []).append((cand.l_mtc, se))
        for (d, tail), pts in sorted(groups.items()):
            pts.sort()
            ax.plot([p[0] * 1e3 for p in pts], [p[1] for p in pts], "o-", ms=3,
                    label=f"on {d:g} s, tail {tail:g} s")
        ax.axhline(self.standard_se, color="k", ls="--", label="standard experiment")
        ax.axhline(self.greedy_se, color="C3", ls=":", label="greedy design")
        ax.set_yscale("log")
        ax.set_xlabel("l_MTC [mm]")
        ax.set_ylabel(f"expected SE of {self.target}")
        ax.legend(fontsize=6)
        return fig


def _describe(cands: Sequence[Candidate]) -> str:
    counts: dict[Candidate, int] = {}
    for cand in cands:
        counts[cand] = counts.get(cand, 0) + 1
    return "; ".join(f"{n} x {cand.label()}" if n > 1 else cand.label()
                     for cand, n in counts.items())


def nuisance_default(comb: Combination, target: str) -> list[str]:
    """The parameters a comparison fits by default (without Hatze eta), minus the target."""
    from .sensitivity import default_parameters

    return [n for n in default_parameters(comb, "fitted") if n != target]


def design(comb: Combination, params: ModelParameters, target: str = "eccentric.S_e",
           nuisance: Optional[Sequence[str]] = None, sigma: float = 0.05, dt: float = 1e-3,
           candidates: Optional[Sequence[Candidate]] = None, n_trials: int = 8,
           standard: Optional[Sequence[Candidate]] = None, switching: bool = True,
           ridge: float = 1e-8) -> DesignResult:
    """Search candidate ICEs for the experiment that minimises the expected SE of ``target``.

    Parameters
    ----------
    comb, params
        The model and the (assumed true) parameter values.
    target
        Qualified name of the parameter of interest.
    nuisance
        Other parameters estimated together with it (default: the default fitted ones).
    sigma, dt
        Force noise sd [N] and sampling interval [s].
    candidates
        Candidate ICEs (default :func:`candidate_grid`).
    n_trials
        ICEs per experiment (8, as the standard protocol).
    switching
        Treat each ICE's t_on and t_off as nuisance parameters.
    """
    specs = comb.specs()
    if target not in specs:
        raise MusclebenchError(f"unknown parameter {target!r} for {comb.name} "
                               f"(known: {', '.join(specs)})")
    nuis = list(nuisance) if nuisance is not None else nuisance_default(comb, target)
    bad = [n for n in nuis if n not in specs]
    if bad:
        raise MusclebenchError(f"unknown nuisance parameter(s) {', '.join(bad)} for {comb.name}")
    names = [target] + [n for n in nuis if n != target]
    value = params.flat()[target]
    if value == 0:
        raise MusclebenchError(f"{target} = 0: relative information is undefined")
    cands = list(candidates) if candidates is not None else candidate_grid()
    std = list(standard) if standard is not None else standard_design()

    std_infos = [candidate_info(comb, params, c, names, dt, switching) for c in std]
    failed_std = [ci for ci in std_infos if ci.info is None]
    if failed_std:
        raise SimulationError("standard protocol failed: " + failed_std[0].error)
    std_info = sum(ci.info for ci in std_infos)
    std_se = expected_se(std_info, 0, value, sigma)

    infos, failures = [], []
    for cand in cands:
        ci = candidate_info(comb, params, cand, names, dt, switching)
        if ci.info is None:
            failures.append((cand, ci.error or "simulation failed"))
        else:
            infos.append(ci)
    if not infos:
        raise SimulationError("design: every candidate simulation failed")
    ranked = sorted(((ci.candidate, expected_se(n_trials * ci.info, 0, value, sigma))
                     for ci in infos), key=lambda x: x[1])

    # greedy sequential design
    scale = max(float(np.max(np.diag(ci.info))) for ci in infos)
    total = np.eye(len(names)) * ridge * scale
    chosen: list[Candidate] = []
    path: list[float] = []
    for _ in range(n_trials):
        best = None
        for ci in infos:
            se = expected_se(total + ci.info, 0, value, sigma)
            if best is None or se < best[0]:
                best = (se, ci)
        assert best is not None
        total = total + best[1].info
        chosen.append(best[1].candidate)
        path.append(best[0])
    greedy_info = sum(ci.info for c in chosen for ci in infos if ci.candidate == c)
    return DesignResult(comb.name, target, names[1:], sigma, dt, n_trials, std, std_se, ranked,
                        chosen, expected_se(greedy_info, 0, value, sigma), path, value,
                        switching, failures)


# -- verification by refitting --------------------------------------------------------------

def refit(comb: Combination, start: ModelParameters, experiment: Sequence[Candidate],
          data: Sequence[np.ndarray], names: Sequence[str], dt: float = 1e-3,
          switching: bool = True, max_nfev: int = 30,
          times: Optional[Sequence[np.ndarray]] = None) -> dict[str, Any]:
    """Refit ``names`` and, with ``switching``, each ICE's t_on/t_off to the simulated ``data``
    of ``experiment``, from ``start``: :func:`musclebench.analyses.refit.refit_trials`, the
    comparison's estimator, so the verification tests what a comparison would return.

    ``times`` gives each ICE's sample times (default every ``dt`` from 0 to its t_end).
    Returns ``{"values": {...}, "switching": [(t_on, t_off), ...], "cost": ..., "status": ...,
    "nfev": ...}`` (cost = SSE/2).
    """
    if times is None:
        times = [c.protocol.times(dt) for c in experiment]
    setups = [TrialSetup(f"ice{j}", c.l_mtc, np.asarray(t, float), c.protocol)
              for j, (c, t) in enumerate(zip(experiment, times))]
    res = refit_trials(comb, start, setups, data, names, switching, max_nfev, "design refit")
    sw = None
    if switching:
        sw = [(res.values[f"switch.{s.label}.t_on"], res.values[f"switch.{s.label}.t_off"])
              for s in setups]
    return {"values": {n: res.values[n] for n in names}, "switching": sw,
            "cost": 0.5 * res.sse, "status": res.status, "nfev": res.nfev}


def verify(comb: Combination, params: ModelParameters, experiments: Mapping[str, Sequence[Candidate]],
           target: str = "eccentric.S_e", nuisance: Optional[Sequence[str]] = None,
           sigma: float = 0.05, dt: float = 1e-3, repeats: int = 5, seed: int = 0,
           switching: bool = True) -> dict[str, Any]:
    """Simulate noisy data under each experiment and refit; empirical sd of the target.

    Noise is ``numpy.random.default_rng(seed)`` Gaussian of sd ``sigma``, drawn repeat by
    repeat, experiment by experiment, ICE by ICE. Refits start at the true values.
    """
    nuis = list(nuisance) if nuisance is not None else nuisance_default(comb, target)
    names = [target] + [n for n in nuis if n != target]
    truth = params.flat()[target]
    rng = np.random.default_rng(seed)
    out: dict[str, Any] = {"target": target, "truth": truth, "repeats": repeats, "seed": seed,
                           "nuisance": names[1:], "experiments": {}}
    clean = {name: forces_at(comb, params, [TrialSetup(f"ice{j}", c.l_mtc, c.protocol.times(dt),
                                                        c.protocol) for j, c in enumerate(exp)])
             for name, exp in experiments.items()}
    est: dict[str, list[float]] = {name: [] for name in experiments}
    for _ in range(repeats):
        for name, exp in experiments.items():
            data = [f + rng.normal(0.0, sigma, f.size) for f in clean[name]]
            r = refit(comb, params, exp, data, names, dt, switching)
            est[name].append(r["values"][target])
    for name, vals in est.items():
        v = np.array(vals)
        out["experiments"][name] = {
            "estimates": v.tolist(),
            "mean": float(v.mean()),
            "empirical_sd": float(v.std(ddof=1)) if v.size > 1 else None,
            "rmse": float(np.sqrt(np.mean((v - truth) ** 2))),
        }
    return out
