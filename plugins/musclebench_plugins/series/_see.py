"""The serial elastic element shared by the built-in series sub-models (docs/model.md §4).

ℓ_nll = (1 + ΔU_nll) ℓ_SEE0, ν_SEE = ΔU_nll/ΔU_l, K_nl = ΔF_SEE0/(ΔU_nll ℓ_SEE0)^ν_SEE,
K_l = ΔF_SEE0/(ΔU_l ℓ_SEE0): zero when slack, power law up to ℓ_nll, linear beyond (the slope
is continuous at ℓ_nll).
"""
from musclebench import ParameterSet, SeriesElement, param
from musclebench.model.elements import power


class SEEParameters(ParameterSet):
    l_SEE0: float = param(0.045, 1e-4, 2.0, "m", "SEE slack length")
    dU_nll: float = param(0.1825, 0.001, 1.0, "1", "relative SEE stretch at the end of the toe region")
    dU_l: float = param(0.073, 0.001, 1.0, "1", "relative SEE stretch per dF_SEE0 in the linear region")
    dF_SEE0: float = param(60.0, 0.01, 1e5, "N", "SEE force at the end of the toe region")


class SEEBase(SeriesElement):
    """SEE with a toe region and a linear region; subclasses define the damping."""

    @staticmethod
    def see_force(l_see, p):
        l0 = p.l_SEE0
        if l_see <= l0:
            return 0.0
        l_nll = (1.0 + p.dU_nll) * l0
        if l_see < l_nll:
            return p.dF_SEE0 * power((l_see - l0) / (p.dU_nll * l0), p.dU_nll / p.dU_l)
        return p.dF_SEE0 + p.dF_SEE0 / (p.dU_l * l0) * (l_see - l_nll)

    @staticmethod
    def slack_length(p):
        return p.l_SEE0


def d_max(D_SE, ce):
    """Damping scale d_max = D_SE F_max A_rel0 / (ℓ_opt B_rel0) [N s/m]."""
    return D_SE * ce.F_max * ce.A_rel0 / (ce.l_opt * ce.B_rel0)
