"""The plugin contract: one class per sub-model role, whose laws are plain scalar functions.

A sub-model is a small object with a ``name``, a pydantic ``Parameters`` model (see
:func:`musclebench.param`) and the laws of its role, each a ``@staticmethod`` of floats (and
tuples of floats) with parameters reached by name (``p.tau``, ``ce.F_max``). The kernel compiler
(:mod:`musclebench.kernel`) composes the laws of one sub-model per role with the core laws of
:mod:`musclebench.model.elements` into one compiled ICE kernel per combination; the same source
also runs uncompiled. Built-in and third-party sub-models are treated identically: nothing in
the core knows a sub-model by name. docs/plugins.md is the guide.
"""
from __future__ import annotations

from types import MappingProxyType
from typing import Callable, ClassVar, Mapping, Optional, Sequence

from ..parameters import ParameterSet

ROLES = ("activation", "eccentric", "series")

#: The laws of each role: (name, required). An optional law left at ``None`` is derived by the
#: core or replaced by a root solve (see each role class).
LAWS: dict[str, tuple[tuple[str, bool], ...]] = {
    "activation": (("initial_state", True), ("derivative", True), ("activity", True)),
    "eccentric": (("force", False), ("hyperbola", False)),
    "series": (("see_force", True), ("slack_length", True), ("damping", False),
               ("sde_force", False)),
}

#: Laws of a role that are alternatives to one another: exactly one of each group is used. If a
#: class hierarchy defines more than one, the definition in the most derived class wins (a
#: subclass of a hyperbola branch that defines ``force`` runs its ``force``); two of a group
#: defined in one class are refused. Setting a law to ``None`` in a subclass removes it.
ALTERNATIVES: dict[str, tuple[tuple[str, ...], ...]] = {
    "activation": (),
    "eccentric": (("force", "hyperbola"),),
    "series": (("sde_force", "damping"),),
}

#: The arguments of every law, as the kernel passes them (positionally). ``ce`` is the record of
#: the core parameters, ``p`` that of the sub-model's own, ``x`` the activation state tuple:
#: the attributes a law reads from ``ce`` and ``p`` (and the entries of ``x``) are checked
#: against the parameter sets (and ``state_names``) when the plugin registers.
LAW_ARGUMENTS: dict[str, dict[str, tuple[str, ...]]] = {
    "activation": {"initial_state": ("p",), "derivative": ("x", "sigma", "l_ce", "ce", "p"),
                   "activity": ("x", "l_ce", "ce", "p")},
    "eccentric": {"force": ("v", "q", "fisom", "a_rel", "b_rel", "ce", "p"),
                  "hyperbola": ("q", "fisom", "a_rel", "b_rel", "ce", "p")},
    "series": {"see_force": ("l_see", "p"), "slack_length": ("p",), "damping": ("ce", "p"),
               "sde_force": ("dv", "f_ce_pee", "ce", "p")},
}

Law = Optional[Callable[..., object]]


class SubModel:
    """Attributes shared by every role.

    Attributes
    ----------
    role
        One of :data:`ROLES`.
    name
        Unique within its role, e.g. ``"hatze"``.
    Parameters
        The pydantic parameter model (subclass of :class:`musclebench.ParameterSet`).
    fitted_by_default
        Names of the parameters a comparison fits unless told otherwise.
    exclusive
        Groups of parameters that enter the model only as a product and must never be fitted
        together (e.g. Hatze's ``c`` and ``eta``).
    citation
        Short reference shown in listings.
    preset_values
        ``{preset name: {parameter: value}}``: this sub-model's values in presets registered by
        other plugins (e.g. ``{"piglet": {"tau_act": 0.02}}``), added to the preset's group
        ``role:name`` when the registry is built. A value the preset's owner already sets for
        this sub-model (through its role or ``role:name`` group) cannot be changed: the
        extension is then refused and reported in :attr:`musclebench.registry.Registry.problems`.
    """

    role: ClassVar[str] = ""
    name: str = ""
    Parameters: type[ParameterSet] = ParameterSet
    fitted_by_default: Sequence[str] = ()
    exclusive: Sequence[Sequence[str]] = ()
    citation: str = ""
    description: str = ""
    preset_values: Mapping[str, Mapping[str, float]] = MappingProxyType({})

    def __repr__(self) -> str:
        return f"<{self.role} {self.name!r}>"


class ActivationModel(SubModel):
    """Activation dynamics: stimulation σ(t) → activity q, with any number of states.

    Laws (``@staticmethod``; ``x`` is a tuple with one float per entry of ``state_names``):

    ``initial_state(p) -> tuple``
        The state at t = 0, at rest for σ = 0.
    ``derivative(x, sigma, l_ce, ce, p) -> tuple``
        d(state)/dt for stimulation σ ∈ {0, 1}.
    ``activity(x, l_ce, ce, p) -> float``
        Activity q in (0, 1].
    """

    role: ClassVar[str] = "activation"
    state_names: Sequence[str] = ("q",)
    initial_state: Law = None
    derivative: Law = None
    activity: Law = None


class EccentricBranch(SubModel):
    """CE force for lengthening (v > 0), continuous with the concentric branch at v = 0.

    Define one of (``@staticmethod``):

    ``force(v, q, fisom, a_rel, b_rel, ce, p) -> float``
        F_CE / F_max at lengthening speed v > 0 [m/s]; equals ``q*fisom`` at v = 0 and increases
        with v. The CE velocity is then found by a safeguarded root solve.
    ``hyperbola(q, fisom, a_rel, b_rel, ce, p) -> (A_rel_e, B_rel_e)``
        For a Hill hyperbola: its constants. The core derives the force from them and uses the
        closed-form CE velocity where the series element allows it.

    If a class hierarchy defines both, the most derived definition wins (see
    :data:`ALTERNATIVES`).
    """

    role: ClassVar[str] = "eccentric"
    force: Law = None
    hyperbola: Law = None


class SeriesElement(SubModel):
    """Serial elastic element (SEE) and serial damping element (SDE).

    Laws (``@staticmethod``):

    ``see_force(l_see, p) -> float``
        SEE force [N], non-decreasing in ℓ_SEE.
    ``slack_length(p) -> float``
        Largest SEE length with zero force [m].

    and one of

    ``damping(ce, p) -> (d_max, R_SE)``
        For F_SDE = d_max((1 − R_SE)(F_CE + F_PEE)/F_max + R_SE)·(v_MTC − v_CE) (``(0.0, 1.0)``:
        no damping); enables the closed-form CE velocity.
    ``sde_force(dv, f_ce_pee, ce, p) -> float``
        Any other SDE law, F_SDE [N] at SEE elongation rate ``dv`` and F_CE + F_PEE.

    If a class hierarchy defines both ``damping`` and ``sde_force``, the most derived definition
    wins (see :data:`ALTERNATIVES`).
    """

    role: ClassVar[str] = "series"
    see_force: Law = None
    slack_length: Law = None
    damping: Law = None
    sde_force: Law = None
