"""Hatze (1977) activation dynamics, as in Rockenfeller et al. (2015) and Haeufle et al. (2014).

State γ (normalised free Ca²⁺), dγ/dt = m(σ − γ);
q = (q0 + (ργ)^ν) / (1 + (ργ)^ν), ρ(ℓ_CE) = c η (k − 1)/(k − ℓ_CE/ℓ_opt) · ℓ_CE/ℓ_opt.
"""
from musclebench import ActivationModel, ParameterSet, hookimpl, param
from musclebench.model.elements import power


class HatzeParameters(ParameterSet):
    m: float = param(11.3, 0.5, 100.0, "1/s", "rate constant of the Ca2+ dynamics")
    c: float = param(1.373e-4, 1e-6, 1e-2, "mol/L", "Ca2+ scale (enters only as c*eta)")
    eta: float = param(5.27e4, 1e2, 1e7, "L/mol", "Ca2+ sensitivity (enters only as c*eta)")
    k: float = param(2.9, 1.1, 10.0, "1", "length-dependence constant")
    nu: float = param(3.0, 1.0, 6.0, "1", "Hill exponent of the Ca2+ binding")
    q0: float = param(0.005, 1e-6, 0.2, "1", "resting activity")


class Hatze(ActivationModel):
    name = "hatze"
    Parameters = HatzeParameters
    state_names = ("gamma",)
    fitted_by_default = ("m", "c", "k", "nu", "q0")
    exclusive = (("c", "eta"),)
    citation = "Hatze 1977; Rockenfeller et al. 2015"
    description = "Hatze Ca2+ dynamics with length-dependent activity"

    @staticmethod
    def initial_state(p):
        return (0.0,)

    @staticmethod
    def derivative(x, sigma, l_ce, ce, p):
        return (p.m * (sigma - x[0]),)

    @staticmethod
    def activity(x, l_ce, ce, p):
        rel = l_ce / ce.l_opt
        rho = p.c * p.eta * (p.k - 1.0) / (p.k - rel) * rel
        # an integrator can undershoot γ slightly below 0 at rest; (ργ)^ν needs γ ≥ 0
        g = power(rho * max(x[0], 0.0), p.nu)
        return (p.q0 + g) / (1.0 + g)


@hookimpl
def register_submodels(register):
    register(Hatze())
