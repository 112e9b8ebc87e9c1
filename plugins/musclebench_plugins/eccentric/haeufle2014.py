"""Eccentric Hill hyperbola of van Soest & Bobbert (1993) as in Haeufle et al. (2014).

B_rel,e = q F_isom (1 − F_e)/(q F_isom + A_rel) · B_rel/S_e,  A_rel,e = −F_e q F_isom.
The branch declares its hyperbola constants; the core derives the force from them and solves
the force equilibrium in closed form (docs/model.md §5).
"""
from musclebench import EccentricBranch, ParameterSet, hookimpl, param


class EccentricParameters(ParameterSet):
    S_e: float = param(2.0, 1.0, 10.0, "1", "ratio of eccentric to concentric slope at v = 0")
    F_e: float = param(1.8, 1.05, 3.0, "1", "eccentric force asymptote (x F_max q F_isom)")


class Haeufle2014(EccentricBranch):
    name = "haeufle2014"
    Parameters = EccentricParameters
    fitted_by_default = ("S_e", "F_e")
    citation = "van Soest & Bobbert 1993; Haeufle et al. 2014"
    description = "eccentric Hill hyperbola"

    @staticmethod
    def hyperbola(q, fisom, a_rel, b_rel, ce, p):
        qf = q * fisom
        b_e = qf * (1.0 - p.F_e) / (qf + a_rel) * b_rel / p.S_e
        return -p.F_e * qf, b_e


@hookimpl
def register_submodels(register):
    register(Haeufle2014())
