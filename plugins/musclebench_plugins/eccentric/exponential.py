"""Exponential eccentric branch with the same continuity, slope ratio S_e and asymptote F_e as the
hyperbola of van Soest & Bobbert (1993); an alternative shape for model comparison.

F_CE = F_max q F_isom [F_e − (F_e − 1) exp(−v/v_e)],
v_e = q F_isom (F_e − 1) ℓ_opt B_rel / (S_e (q F_isom + A_rel)).
"""
import math

from musclebench import EccentricBranch, hookimpl

from .haeufle2014 import EccentricParameters


class Exponential(EccentricBranch):
    name = "exponential"
    Parameters = EccentricParameters
    fitted_by_default = ("S_e", "F_e")
    citation = "alternative to van Soest & Bobbert 1993 with the same S_e, F_e"
    description = "exponential approach to the eccentric asymptote"

    @staticmethod
    def force(v, q, fisom, a_rel, b_rel, ce, p):
        qf = q * fisom
        v_e = qf * (p.F_e - 1.0) * ce.l_opt * b_rel / (p.S_e * (qf + a_rel))
        return qf * (p.F_e - (p.F_e - 1.0) * math.exp(-v / v_e))


@hookimpl
def register_submodels(register):
    register(Exponential())
