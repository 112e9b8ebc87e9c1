"""An activation sub-model with separate activation and deactivation time constants.

This is a complete third-party musclebench plugin. Its laws are plain scalar functions
(``@staticmethod``, ``math`` only, parameters by name); musclebench compiles them into the ICE
kernel of every combination that uses it, exactly like the built-ins' laws.

Model
-----
State q (the activity itself), q(0) = q0. With the target s = max(σ, q0),

    dq/dt = (s − q) / τ_act    if s > q   (activation)
    dq/dt = (s − q) / τ_deact  otherwise  (deactivation)

so q rises towards 1 with τ_act while stimulated and relaxes back to the resting activity q0 with
τ_deact after switch-off; q never decays below q0. With τ_act = τ_deact = τ this is the classic
first-order activation of Zajac (1989) with β = 1 (apart from the q0 floor); the asymmetry follows
the observation that deactivation is slower than activation (Zajac 1989; Winters 1995).
"""
from __future__ import annotations

from musclebench import ActivationModel, ParameterSet, hookimpl, param

__version__ = "0.1.0"


class AsymmetricParameters(ParameterSet):
    """Parameters of :class:`AsymmetricActivation` (bounds are also the bounds of a fit)."""

    q0: float = param(1e-4, 1e-6, 0.2, "1", "resting activity (floor of q)")
    tau_act: float = param(0.02, 1e-3, 0.5, "s", "activation time constant")
    tau_deact: float = param(0.05, 1e-3, 1.0, "s", "deactivation time constant")


class AsymmetricActivation(ActivationModel):
    """First-order activation with τ_act for rising and τ_deact for falling activity."""

    name = "asymmetric"
    Parameters = AsymmetricParameters
    state_names = ("q",)
    fitted_by_default = ("tau_act", "tau_deact")
    citation = "Zajac 1989 (first-order activation), separate time constants"
    description = "first-order activation with separate activation/deactivation time constants"

    @staticmethod
    def initial_state(p):
        """At rest: q = q0."""
        return (p.q0,)

    @staticmethod
    def derivative(x, sigma, l_ce, ce, p):
        """dq/dt towards max(σ, q0), with τ_act when rising and τ_deact when falling."""
        target = max(sigma, p.q0)
        tau = p.tau_act if target > x[0] else p.tau_deact
        return ((target - x[0]) / tau,)

    @staticmethod
    def activity(x, l_ce, ce, p):
        """The activity is the state, kept in [q0, 1] against integrator round-off."""
        return min(max(x[0], p.q0), 1.0)


@hookimpl
def register_submodels(register):
    """Register the sub-model with musclebench (called once when the registry is built)."""
    register(AsymmetricActivation())
