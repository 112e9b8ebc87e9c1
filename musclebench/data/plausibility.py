"""Plausibility of a dataset against its own model parameters (preset and fixed values).

:func:`check_plausibility` (no model) and :func:`model_plausibility` (the reference model) return
``(errors, warnings)``:

errors (the dataset is refused)
    :func:`musclebench.data.load_dataset` raises for those that need no model,
    :func:`musclebench.data.model_checks.check_dataset` reports the others:

    - the robust peak force is above :data:`FORCE_ERROR_FACTOR` x F_max when F_max is held
      fixed by the dataset, or above :data:`FORCE_ERROR_FACTOR_PRESET` x F_max when F_max is
      only the preset's start value (forces in mN?);
    - an MTC length at which the model has no static equilibrium at rest, or where the CE
      would rest beyond :data:`L_CE_MAX_REL` x l_opt or the passive force would exceed
      :data:`PASSIVE_ERROR_FACTOR` x F_max (a length in mm, or far outside the muscle's range);
      such lengths would crash or mislead every simulation;
    - times implausible as seconds (in ms?): a stimulation lasting more than
      :data:`MAX_STIMULATION` s, a protocol whose ``t_end`` is more than
      :data:`MAX_AFTER_STIMULATION` s after ``t_off``, a trial whose samples end before its
      stimulation starts, or one with fewer than :data:`MIN_STIMULATED_SAMPLES` samples during
      its stimulation (t_on ≤ t ≤ t_off; unless t_on = t_off).

warnings (printed, the dataset is still used)
    - the robust peak above :data:`FORCE_WARN_FACTOR` (fixed F_max) or
      :data:`FORCE_WARN_FACTOR_PRESET` (preset F_max) x F_max, but below the error, or below
      :data:`FORCE_LOW_FACTOR` x F_max (forces in kN?);
    - a dead channel: a trial whose force is constant (e.g. all zero);
    - a single spike: one sample far above everything else in its trial;
    - a passive force at rest above :data:`PASSIVE_WARN_FACTOR` x F_max.

The model quantities come from the dataset's preset with its fixed parameters, evaluated with
the reference combination (:data:`musclebench.data.literature.REFERENCE_COMBINATION`, or the dataset's
``truth.combination``). If the parameters cannot be built, the model checks are skipped.
"""
from __future__ import annotations

import math
from typing import Optional, Sequence

import numpy as np

FORCE_ERROR_FACTOR = 3.0
#: The same when F_max is only the preset's start value (fitted, another animal's, ...).
FORCE_ERROR_FACTOR_PRESET = 30.0
FORCE_WARN_FACTOR = 1.5
FORCE_WARN_FACTOR_PRESET = 5.0
FORCE_LOW_FACTOR = 1e-3
PASSIVE_ERROR_FACTOR = 3.0
PASSIVE_WARN_FACTOR = 1.5
L_CE_MAX_REL = 2.0
MAX_STIMULATION = 60.0
#: Longest recording after the stimulation ends [s] (relaxation takes well under a second; a
#: recording in ms read as s goes on for minutes).
MAX_AFTER_STIMULATION = 60.0
#: Fewest samples during a trial's stimulation (a recording in ms read as s at 1 kHz has one
#: sample per second, so a 1 s stimulation holds one or two).
MIN_STIMULATED_SAMPLES = 3
#: The end of the messages about time units (``datasets new`` adds what to do).
TIMES_IN_MS = "times and protocol must both be in seconds (are the times in ms?)"
#: A spike: one sample above SPIKE_FACTOR x the trial's next-highest sample (and above 1 N).
SPIKE_FACTOR = 3.0


def reference_model(meta, registry=None):
    """(combination, parameters) of the reference model for this metadata, or None."""
    try:
        from ..registry import combination
        from .literature import REFERENCE_COMBINATION

        names = REFERENCE_COMBINATION
        if meta.truth is not None and meta.truth.combination.count("/") == 2:
            names = tuple(meta.truth.combination.split("/"))
        comb = combination(*names, registry=registry)
        fixed = {k: v for k, v in meta.fixed_parameters.items() if k in comb.specs()}
        return comb, comb.parameters(meta.preset, fixed)
    except Exception:  # noqa: BLE001 - unknown preset etc. are reported elsewhere
        return None


def robust_peak(force: np.ndarray) -> float:
    """The peak force ignoring up to a few isolated samples (the 3rd-highest value)."""
    f = np.sort(np.asarray(force, float))
    return float(f[-min(3, f.size)]) if f.size else 0.0


class _Unavailable(Exception):
    """The model API needed for the check is missing (then the length checks are skipped)."""


def rest_state(comb, params, l_mtc: float) -> tuple[Optional[float], Optional[float], str]:
    """(l_CE, passive force) of the static equilibrium at rest, or (None, None, reason).

    Raises :class:`_Unavailable` if the model does not offer what the check needs (so that an
    API change skips the check instead of rejecting every length)."""
    try:
        from ..simulate import initial_length

        slack_length = comb.series.slack_length
        see_force = comb.series.see_force
        ce = params.ce
        float(ce.F_max), float(ce.l_opt)
    except (ImportError, AttributeError, TypeError) as exc:
        raise _Unavailable(str(exc)) from None
    try:
        slack = slack_length(params.series)
        if l_mtc <= slack:
            return None, None, (f"not longer than the SEE slack length l_SEE0 = {slack:g} m "
                                "(no isometric equilibrium)")
        l_ce = float(initial_length(comb, params, float(l_mtc)))
        force = float(see_force(l_mtc - l_ce, params.series))
    except Exception as exc:  # noqa: BLE001 - any failure means: no usable equilibrium
        return None, None, f"no static equilibrium at rest ({type(exc).__name__}: {exc})"
    if not (math.isfinite(l_ce) and math.isfinite(force)):
        return None, None, "no finite static equilibrium at rest"
    return l_ce, force, ""


def length_problem(comb, params, l_mtc: float) -> tuple[Optional[str], Optional[str]]:
    """(error, warning) for one MTC length under a model (each None if fine)."""
    try:
        l_ce, force, why = rest_state(comb, params, l_mtc)
    except _Unavailable:
        return None, None
    ce = params.ce
    ref = f"l_SEE0 + l_opt = {params.series.l_SEE0 + ce.l_opt:g} m" \
        if hasattr(params.series, "l_SEE0") else f"l_opt = {ce.l_opt:g} m"
    if l_ce is None:
        return f"l_MTC = {l_mtc:g} m: {why}; the model's reference length is {ref}", None
    if l_ce > L_CE_MAX_REL * ce.l_opt:
        return (f"l_MTC = {l_mtc:g} m: the CE would rest at {l_ce / ce.l_opt:.3g} l_opt (> "
                f"{L_CE_MAX_REL:g} l_opt) with a passive force of {force:.4g} N; far longer "
                f"than the model's reference length {ref} (lengths are in metres)"), None
    if force > PASSIVE_ERROR_FACTOR * ce.F_max:
        return (f"l_MTC = {l_mtc:g} m: the passive force at rest would be {force:.4g} N = "
                f"{force / ce.F_max:.3g} F_max (> {PASSIVE_ERROR_FACTOR:g} F_max = "
                f"{PASSIVE_ERROR_FACTOR * ce.F_max:g} N); far longer than the model's "
                f"reference length {ref}"), None
    if force > PASSIVE_WARN_FACTOR * ce.F_max:
        return None, (f"l_MTC = {l_mtc:g} m: passive force at rest {force:.4g} N = "
                      f"{force / ce.F_max:.3g} F_max; unusually long for {ref}")
    return None, None


def _dead(force: np.ndarray) -> bool:
    return bool(force.size) and float(np.max(force)) == float(np.min(force))


def _force_scale(meta, tid: str, force: np.ndarray, fmax: Optional[float],
                 errors: list[str], warns: list[str]) -> None:
    """The robust peak of one trial against F_max (fixed by the dataset, or the preset's)."""
    if not fmax or not fmax > 0 or _dead(force):
        return  # an impossible F_max is reported by the name checks (out of bounds)
    fixed = "ce.F_max" in meta.fixed_parameters
    limit = FORCE_ERROR_FACTOR if fixed else FORCE_ERROR_FACTOR_PRESET
    warn_at = FORCE_WARN_FACTOR if fixed else FORCE_WARN_FACTOR_PRESET
    source = "held fixed by the dataset" if fixed else (
        f"of preset {meta.preset!r}" if meta.preset else "the sub-models' default, no preset")
    peak = robust_peak(force)
    if peak > limit * fmax:
        errors.append(f"trials.csv: trial {tid!r}: peak force {peak:.6g} N is "
                      f"{peak / fmax:.3g} x F_max = {fmax:g} N ({source}; at most "
                      f"{limit:g} x F_max is accepted); forces must be in newtons "
                      "(are they in mN?)")
    elif peak > warn_at * fmax:
        warns.append(f"trials.csv: trial {tid!r}: peak force {peak:.6g} N is "
                     f"{peak / fmax:.3g} x F_max = {fmax:g} N ({source})")
    elif 0 < peak < FORCE_LOW_FACTOR * fmax:
        warns.append(f"trials.csv: trial {tid!r}: peak force {peak:.3g} N is below "
                     f"{FORCE_LOW_FACTOR:g} x F_max = {fmax:g} N (forces in kN?)")


def check_plausibility(meta, trials: Sequence) -> tuple[list[str], list[str]]:
    """Errors and warnings of ``trials`` (objects with id, l_mtc, time, force) under ``meta``
    that need no model (those of :func:`model_plausibility` do): units of times and protocol,
    dead channels, spikes, and the force scale against an F_max the dataset holds fixed."""
    errors: list[str] = []
    warns: list[str] = []
    bad_protocol: set[str] = set()  # [protocol] or trial ids whose protocol is refused
    for field, p in [("protocol", meta.protocol)] + [
            (f"trial_protocols.{tid}", meta.trial_protocol(tid)) for tid in meta.trial_protocols]:
        if p.t_off - p.t_on > MAX_STIMULATION:
            errors.append(f"dataset.toml field '{field}': stimulation from {p.t_on:g} to "
                          f"{p.t_off:g} lasts {p.t_off - p.t_on:g} s (> {MAX_STIMULATION:g} s); "
                          f"{TIMES_IN_MS}")
        elif p.t_end - p.t_off > MAX_AFTER_STIMULATION:
            errors.append(f"dataset.toml field '{field}': t_end = {p.t_end:g} s is "
                          f"{p.t_end - p.t_off:g} s after the stimulation ends (t_off = "
                          f"{p.t_off:g} s; at most {MAX_AFTER_STIMULATION:g} s is accepted); "
                          f"{TIMES_IN_MS}")
        else:
            continue
        bad_protocol.add(field.partition(".")[2] or "protocol")
    for tr in trials:
        tid = tr.id
        t = np.asarray(tr.time, float)
        f = np.asarray(tr.force, float)
        p = meta.trial_protocol(tid)
        t_on = p.t_on
        if t.size and t[-1] < t_on:
            errors.append(f"trials.csv: trial {tid!r} ends at {t[-1]:g} s, before the "
                          f"stimulation starts (t_on = {t_on:g} s): {TIMES_IN_MS}")
        elif p.t_off > p.t_on and (tid if tid in meta.trial_protocols
                                   else "protocol") not in bad_protocol:
            n_on = int(np.count_nonzero((t >= p.t_on) & (t <= p.t_off)))
            if n_on < MIN_STIMULATED_SAMPLES:
                errors.append(f"trials.csv: trial {tid!r}: {n_on} of its {t.size} samples "
                              f"(t {t[0]:g}..{t[-1]:g} s) lie within its stimulation "
                              f"{p.t_on:g}..{p.t_off:g} s (at least "
                              f"{MIN_STIMULATED_SAMPLES} are needed): {TIMES_IN_MS}")
        dead = _dead(f)
        if dead:
            warns.append(f"trials.csv: trial {tid!r}: force is constant at {f[0]:g} N over "
                         f"all {f.size} samples (a dead channel?)")
        if f.size >= 3 and not dead:
            order = np.argsort(f)
            top, second = float(f[order[-1]]), float(f[order[-2]])
            if top > 1.0 and top > SPIKE_FACTOR * max(second, 0.0) + 1.0:
                i = int(order[-1])
                warns.append(f"trials.csv: trial {tid!r}: a single spike of {top:.6g} N at "
                             f"t = {t[i]:g} s (the next-highest sample is {second:.6g} N)")
        _force_scale(meta, tid, f, meta.fixed_parameters.get("ce.F_max"), errors, warns)
    return errors, warns


def model_plausibility(meta, trials: Sequence, model) -> tuple[list[str], list[str]]:
    """The errors and warnings that need the reference model ``(combination, parameters)``
    (:func:`reference_model`; none if it is ``None``): the force scale against the preset's
    F_max when the dataset does not fix it, and every length against the model at rest."""
    errors: list[str] = []
    warns: list[str] = []
    if model is None:
        return errors, warns
    checked: dict[float, tuple[Optional[str], Optional[str]]] = {}
    for tr in trials:
        if "ce.F_max" not in meta.fixed_parameters:
            _force_scale(meta, tr.id, np.asarray(tr.force, float), model[1].ce.F_max, errors,
                         warns)
        key = float(tr.l_mtc)
        if key not in checked:
            checked[key] = length_problem(*model, key)
        err, warn = checked[key]
        if err:
            errors.append(f"trials.csv: trial {tr.id!r}: {err}")
        elif warn:
            warns.append(f"trials.csv: trial {tr.id!r}: {warn}")
    return errors, warns
