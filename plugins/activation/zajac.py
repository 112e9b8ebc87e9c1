"""Zajac (1989) first-order activation dynamics with the q0 shift of Kleinbach et al. (2017).

dq/dt = [σ − σ(1 − β)(q − q0) − β(q − q0)] / τ; deactivation time constant τ/β.
"""
import numpy as np

from musclebench import ActivationModel, ParameterSet, hookimpl, param
from musclebench.kernels import ACT_ZAJAC


class ZajacParameters(ParameterSet):
    q0: float = param(1e-4, 1e-6, 0.2, "1", "resting activity")
    tau: float = param(0.025, 1e-3, 0.5, "s", "activation time constant")
    beta: float = param(0.5, 0.05, 2.0, "1", "ratio of activation to deactivation time constant")


class Zajac(ActivationModel):
    name = "zajac"
    Parameters = ZajacParameters
    state_names = ("q",)
    fitted_by_default = ("q0", "tau", "beta")
    kernel = ACT_ZAJAC
    citation = "Zajac 1989; Kleinbach et al. 2017"
    description = "first-order activation, deactivation time constant tau/beta"

    def initial_state(self, p):
        return np.array([p.q0])

    def derivative(self, state, sigma, l_ce, ce, p):
        dq = state[0] - p.q0
        return np.array([(sigma - sigma * (1.0 - p.beta) * dq - p.beta * dq) / p.tau])

    def activity(self, state, l_ce, ce, p):
        return state[0]


@hookimpl
def register_submodels(register):
    register(Zajac())
