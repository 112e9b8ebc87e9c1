"""A tanh-shaped eccentric force–velocity branch: an example third-party musclebench plugin.

Model
-----
For lengthening speed v > 0,

    F_CE / F_max = q F_isom [1 + (F_e − 1) tanh(v / v_t)],
    v_t = q F_isom (F_e − 1) ℓ_opt B_rel / (S_e (q F_isom + A_rel)),

so that, like the built-in branches, F_CE is continuous with the concentric Hill hyperbola at
v = 0 (value F_max q F_isom), its slope there is S_e times the concentric slope
F_max (q F_isom + A_rel)/(ℓ_opt B_rel), and it approaches the asymptote F_e F_max q F_isom —
faster than the exponential branch near v = 0 and with a sigmoid rather than a hyperbolic
shoulder.

The law is one plain scalar function of floats; musclebench compiles it into the kernel of every
combination that uses it and finds the CE velocity with its safeguarded root solve (there is no
closed form for this branch).
"""
from __future__ import annotations

import math

from musclebench import EccentricBranch, ParameterSet, hookimpl, param

__version__ = "0.1.0"


class TanhParameters(ParameterSet):
    """Parameters of :class:`TanhEccentric` (bounds are also the bounds of a fit)."""

    S_e: float = param(2.0, 1.0, 10.0, "1", "ratio of eccentric to concentric slope at v = 0")
    F_e: float = param(1.8, 1.05, 3.0, "1", "eccentric force asymptote (x F_max q F_isom)")


class TanhEccentric(EccentricBranch):
    """Eccentric branch q F_isom [1 + (F_e − 1) tanh(v / v_t)]."""

    name = "tanh"
    Parameters = TanhParameters
    fitted_by_default = ("S_e", "F_e")
    citation = "example plugin (tanh shape with the S_e, F_e of van Soest & Bobbert 1993)"
    description = "tanh approach to the eccentric asymptote"

    @staticmethod
    def force(v, q, fisom, a_rel, b_rel, ce, p):
        """Normalised CE force F_CE/F_max at lengthening speed v > 0 [m/s]."""
        qf = q * fisom
        v_t = qf * (p.F_e - 1.0) * ce.l_opt * b_rel / (p.S_e * (qf + a_rel))
        return qf * (1.0 + (p.F_e - 1.0) * math.tanh(v / v_t))


@hookimpl
def register_submodels(register):
    """Register the sub-model with musclebench (called once when the registry is built)."""
    register(TanhEccentric())
