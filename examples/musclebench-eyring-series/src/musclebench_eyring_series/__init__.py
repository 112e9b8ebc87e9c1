"""A series element with an Eyring-type serial damping law: an example third-party plugin.

Model
-----
SEE: the nonlinear serial elastic element of the built-in series elements (docs/model.md §4):
zero force when slack (ℓ_SEE ≤ ℓ_SEE0), a power law up to ℓ_nll = (1 + ΔU_nll) ℓ_SEE0 and
linear beyond, with a continuous slope.

SDE: for an SEE elongation rate dv = v_MTC − v_CE [m/s] and F_CE + F_PEE [N],

    F_SDE = d_max [(1 − R_SE)(F_CE + F_PEE)/F_max + R_SE] · v_E asinh(dv / v_E),
    d_max = D_SE F_max A_rel0 / (ℓ_opt B_rel0)   [N s/m],

an Eyring-type (thermally activated) rate law: the damping coefficient of the built-in
``haeufle2014`` series element for |dv| ≪ v_E, and a force growing only logarithmically with the
rate for |dv| ≫ v_E. As v_E → ∞ it becomes the built-in element exactly.

The damping is not linear in dv, so the element declares ``sde_force`` (not ``damping``) and
musclebench solves the force equilibrium for the CE velocity with its root solve.
"""
from __future__ import annotations

import math

from musclebench import ParameterSet, SeriesElement, hookimpl, param
from musclebench.model.elements import power

__version__ = "0.1.0"


class EyringParameters(ParameterSet):
    """Parameters of :class:`EyringSeries` (bounds are also the bounds of a fit)."""

    l_SEE0: float = param(0.045, 1e-4, 2.0, "m", "SEE slack length")
    dU_nll: float = param(0.1825, 0.001, 1.0, "1", "relative SEE stretch at the end of the toe region")
    dU_l: float = param(0.073, 0.001, 1.0, "1", "relative SEE stretch per dF_SEE0 in the linear region")
    dF_SEE0: float = param(60.0, 0.01, 1e5, "N", "SEE force at the end of the toe region")
    D_SE: float = param(0.3, 0.0, 5.0, "1", "dimensionless serial damping")
    R_SE: float = param(0.01, 0.0, 1.0, "1", "force-independent share of the damping")
    v_E: float = param(0.05, 1e-4, 10.0, "m/s", "Eyring rate: the damping saturates beyond it")


class EyringSeries(SeriesElement):
    """Nonlinear SEE with force-dependent Eyring-type (asinh) serial damping."""

    name = "eyring"
    Parameters = EyringParameters
    fitted_by_default = ("D_SE", "R_SE", "v_E")
    citation = "example plugin (Eyring-type rate law on the damping of Haeufle et al. 2014)"
    description = "nonlinear SEE with saturating (asinh) force-dependent serial damping"

    @staticmethod
    def see_force(l_see, p):
        """SEE force [N] at SEE length ``l_see`` [m]."""
        l0 = p.l_SEE0
        if l_see <= l0:
            return 0.0
        l_nll = (1.0 + p.dU_nll) * l0
        if l_see < l_nll:
            return p.dF_SEE0 * power((l_see - l0) / (p.dU_nll * l0), p.dU_nll / p.dU_l)
        return p.dF_SEE0 + p.dF_SEE0 / (p.dU_l * l0) * (l_see - l_nll)

    @staticmethod
    def slack_length(p):
        """Largest SEE length with zero force [m]."""
        return p.l_SEE0

    @staticmethod
    def sde_force(dv, f_ce_pee, ce, p):
        """SDE force [N] at SEE elongation rate ``dv`` [m/s] and F_CE + F_PEE [N]."""
        d_max = p.D_SE * ce.F_max * ce.A_rel0 / (ce.l_opt * ce.B_rel0)
        scale = (1.0 - p.R_SE) * f_ce_pee / ce.F_max + p.R_SE
        return d_max * scale * p.v_E * math.asinh(dv / p.v_E)


@hookimpl
def register_submodels(register):
    """Register the sub-model with musclebench (called once when the registry is built)."""
    register(EyringSeries())
