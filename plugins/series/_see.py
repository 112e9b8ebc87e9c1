"""The serial elastic element shared by the built-in series sub-models (docs/model.md §4)."""
from musclebench import ParameterSet, SeriesElement, param
from musclebench.model.elements import see_force


class SEEParameters(ParameterSet):
    l_SEE0: float = param(0.045, 1e-4, 2.0, "m", "SEE slack length")
    dU_nll: float = param(0.1825, 0.001, 1.0, "1", "relative SEE stretch at the end of the toe region")
    dU_l: float = param(0.073, 0.001, 1.0, "1", "relative SEE stretch per dF_SEE0 in the linear region")
    dF_SEE0: float = param(60.0, 0.01, 1e5, "N", "SEE force at the end of the toe region")


class SEEBase(SeriesElement):
    """SEE with a toe region and a linear region; subclasses define the damping."""

    def see_force(self, l_see, p):
        return see_force(l_see, p.l_SEE0, p.dU_nll, p.dU_l, p.dF_SEE0)

    def slack_length(self, p):
        return p.l_SEE0


def d_max(D_SE: float, ce) -> float:
    """Damping scale d_max = D_SE F_max A_rel0 / (ℓ_opt B_rel0) [N s/m]."""
    return D_SE * ce.F_max * ce.A_rel0 / (ce.l_opt * ce.B_rel0)
