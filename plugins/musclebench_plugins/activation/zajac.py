"""Zajac (1989) first-order activation dynamics with the q0 shift of Kleinbach et al. (2017).

dq/dt = [σ − σ(1 − β)(q − q0) − β(q − q0)] / τ; deactivation time constant τ/β.
"""
from musclebench import ActivationModel, ParameterSet, hookimpl, param


class ZajacParameters(ParameterSet):
    q0: float = param(1e-4, 1e-6, 0.2, "1", "resting activity")
    tau: float = param(0.025, 1e-3, 0.5, "s", "activation time constant")
    beta: float = param(0.5, 0.05, 2.0, "1", "ratio of activation to deactivation time constant")


class Zajac(ActivationModel):
    name = "zajac"
    Parameters = ZajacParameters
    state_names = ("q",)
    fitted_by_default = ("q0", "tau", "beta")
    citation = "Zajac 1989; Kleinbach et al. 2017"
    description = "first-order activation, deactivation time constant tau/beta"

    @staticmethod
    def initial_state(p):
        return (p.q0,)

    @staticmethod
    def derivative(x, sigma, l_ce, ce, p):
        dq = x[0] - p.q0
        return ((sigma - sigma * (1.0 - p.beta) * dq - p.beta * dq) / p.tau,)

    @staticmethod
    def activity(x, l_ce, ce, p):
        return x[0]


@hookimpl
def register_submodels(register):
    register(Zajac())
