"""SEE without serial damping (the reference case of Günther et al. 2007)."""
from musclebench import hookimpl

from ._see import SEEBase, SEEParameters


class Undamped(SEEBase):
    name = "undamped"
    Parameters = SEEParameters
    fitted_by_default = ()
    citation = "Günther et al. 2007"
    description = "nonlinear SEE, no serial damping"

    @staticmethod
    def damping(ce, p):
        return 0.0, 1.0


@hookimpl
def register_submodels(register):
    register(Undamped())
