"""SEE with force-independent serial damping: F_SDE = d_max (v_MTC − v_CE)."""
from musclebench import hookimpl, param

from ._see import SEEBase, SEEParameters, d_max


class ConstantDampingParameters(SEEParameters):
    D_SE: float = param(0.3, 0.0, 5.0, "1", "dimensionless serial damping")


class ConstantDamping(SEEBase):
    name = "constant-damping"
    Parameters = ConstantDampingParameters
    fitted_by_default = ("D_SE",)
    citation = "linear serial damping (cf. Günther et al. 2007)"
    description = "nonlinear SEE with constant serial damping"

    @staticmethod
    def damping(ce, p):
        return d_max(p.D_SE, ce), 1.0


@hookimpl
def register_submodels(register):
    register(ConstantDamping())
