"""SEE with force-dependent serial damping (Haeufle et al. 2014; Günther et al. 2007).

F_SDE = d_max [(1 − R_SE)(F_CE + F_PEE)/F_max + R_SE] (v_MTC − v_CE).
"""
from musclebench import hookimpl, param

from ._see import SEEBase, SEEParameters, d_max


class DampedParameters(SEEParameters):
    D_SE: float = param(0.3, 0.0, 5.0, "1", "dimensionless serial damping")
    R_SE: float = param(0.01, 0.0, 1.0, "1", "force-independent share of the damping")


class Haeufle2014Series(SEEBase):
    name = "haeufle2014"
    Parameters = DampedParameters
    fitted_by_default = ("D_SE", "R_SE")
    citation = "Haeufle et al. 2014"
    description = "nonlinear SEE with force-dependent serial damping"

    @staticmethod
    def damping(ce, p):
        return d_max(p.D_SE, ce), p.R_SE


@hookimpl
def register_submodels(register):
    register(Haeufle2014Series())
