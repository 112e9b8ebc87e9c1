"""SEE without serial damping (the reference case of Günther et al. 2007)."""
from musclebench import hookimpl
from musclebench.kernels import SER_UNDAMPED

from ._see import SEEBase, SEEParameters


class Undamped(SEEBase):
    name = "undamped"
    Parameters = SEEParameters
    fitted_by_default = ()
    kernel = SER_UNDAMPED
    citation = "Günther et al. 2007"
    description = "nonlinear SEE, no serial damping"

    def damping(self, ce, p):
        return 0.0, 1.0

    def sde_force(self, dv, f_ce_pee, ce, p):
        return 0.0


@hookimpl
def register_submodels(register):
    register(Undamped())
