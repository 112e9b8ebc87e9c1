"""The plugin contract: one abstract class per sub-model role.

A sub-model is a small object with a ``name``, a pydantic ``Parameters`` model (see
:func:`musclebench.param`) and the force or state law of its role. Plain Python is enough: the
simulator integrates any combination. Built-ins additionally name a compiled ``kernel`` variant
(see :mod:`musclebench.kernels`), which the simulator uses when all three roles of a combination
have one; the Python methods stay the reference and are tested against the kernels.
"""
from __future__ import annotations

from typing import ClassVar, Optional, Sequence

import numpy as np

from ..parameters import ParameterSet
from .elements import CEParameters

ROLES = ("activation", "eccentric", "series")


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
    kernel
        Compiled-kernel variant id, or ``None`` for plain Python.
    citation
        Short reference shown in listings.
    """

    role: ClassVar[str] = ""
    name: str = ""
    Parameters: type[ParameterSet] = ParameterSet
    fitted_by_default: Sequence[str] = ()
    exclusive: Sequence[Sequence[str]] = ()
    kernel: Optional[int] = None
    citation: str = ""
    description: str = ""

    def __repr__(self) -> str:
        return f"<{self.role} {self.name!r}>"


class ActivationModel(SubModel):
    """Activation dynamics: stimulation σ(t) → activity q.

    Subclasses define ``state_names``, :meth:`initial_state`, :meth:`derivative` and
    :meth:`activity`. The state must be at rest for σ = 0 at its initial value.
    """

    role: ClassVar[str] = "activation"
    state_names: Sequence[str] = ("q",)

    def initial_state(self, p: ParameterSet) -> np.ndarray:
        """State at t = 0 (before stimulation)."""
        raise NotImplementedError

    def derivative(
        self, state: np.ndarray, sigma: float, l_ce: float, ce: CEParameters, p: ParameterSet
    ) -> np.ndarray:
        """d(state)/dt."""
        raise NotImplementedError

    def activity(self, state: np.ndarray, l_ce: float, ce: CEParameters, p: ParameterSet) -> float:
        """Activity q in (0, 1]."""
        raise NotImplementedError


class EccentricBranch(SubModel):
    """CE force for lengthening (v > 0).

    It must be continuous with the concentric branch at v = 0 (F = F_max q F_isom) and increase
    with v. ``force`` returns F_CE / F_max.
    """

    role: ClassVar[str] = "eccentric"

    def force(
        self, v: float, q: float, fisom: float, a_rel: float, b_rel: float,
        ce: CEParameters, p: ParameterSet,
    ) -> float:
        """Normalised eccentric CE force F_CE/F_max at lengthening speed v > 0 [m/s]."""
        raise NotImplementedError

    def hyperbola(
        self, q: float, fisom: float, a_rel: float, b_rel: float, p: ParameterSet
    ) -> Optional[tuple[float, float]]:
        """(A_rel,e, B_rel,e) if the branch is a Hill hyperbola (enables the closed-form velocity),
        else ``None``."""
        return None


class SeriesElement(SubModel):
    """Serial elastic element (SEE) and serial damping element (SDE)."""

    role: ClassVar[str] = "series"

    def see_force(self, l_see: float, p: ParameterSet) -> float:
        """SEE force [N] at SEE length ``l_see`` [m]."""
        raise NotImplementedError

    def slack_length(self, p: ParameterSet) -> float:
        """Largest SEE length with zero force [m]."""
        raise NotImplementedError

    def sde_force(
        self, dv: float, f_ce_pee: float, ce: CEParameters, p: ParameterSet
    ) -> float:
        """SDE force [N] for the SEE elongation rate ``dv = v_MTC - v_CE`` and the force
        ``f_ce_pee = F_CE + F_PEE``."""
        raise NotImplementedError

    def damping(self, ce: CEParameters, p: ParameterSet) -> Optional[tuple[float, float]]:
        """(d_max [N s/m], R_SE) if F_SDE = d_max((1 − R_SE)(F_CE + F_PEE)/F_max + R_SE)·dv,
        enabling the closed-form velocity; ``(0.0, 1.0)`` for no damping; ``None`` otherwise."""
        return None
