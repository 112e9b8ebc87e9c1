"""Element laws of the core model (docs/model.md §2) and the serial elastic element (§4).

References: Haeufle et al. (2014) J Biomech 47:1531; Günther et al. (2007) Biol Cybern 97:63;
van Soest & Bobbert (1993) Biol Cybern 69:195. All functions work on floats and on numpy arrays.
"""
from __future__ import annotations

import numpy as np

from ..parameters import ParameterSet, param


class CEParameters(ParameterSet):
    """Contractile element and parallel elastic element (the core, shared by all combinations)."""

    F_max: float = param(30.0, 0.1, 1.0e5, "N", "maximum isometric force")
    l_opt: float = param(0.015, 1.0e-4, 1.0, "m", "optimal CE length")
    dW_des: float = param(0.14, 0.01, 2.0, "1", "width of the descending force-length limb")
    nu_des: float = param(3.0, 0.5, 10.0, "1", "exponent of the descending force-length limb")
    dW_asc: float = param(0.57, 0.01, 2.0, "1", "width of the ascending force-length limb")
    nu_asc: float = param(4.0, 0.5, 10.0, "1", "exponent of the ascending force-length limb")
    A_rel0: float = param(0.1, 0.01, 1.0, "1", "Hill constant a/F_max at full activity")
    B_rel0: float = param(1.0, 0.05, 20.0, "1/s", "Hill constant b/l_opt at full activity")
    L_PEE0: float = param(0.9, 0.5, 1.5, "1", "PEE rest length relative to l_opt")
    nu_PEE: float = param(2.5, 1.0, 5.0, "1", "PEE exponent")
    F_PEE: float = param(1.0, 0.0, 10.0, "1", "PEE force (x F_max) at l_CE = (1 + dW_des) l_opt")


#: Parameters of the core that a fit varies by default (the concentric dynamics).
CE_FITTED_BY_DEFAULT = ("A_rel0", "B_rel0")


def f_isom(l_ce, ce: CEParameters):
    """Normalised isometric force–length relation F_isom(ℓ_CE) in [0, 1]."""
    x = np.asarray(l_ce, dtype=float) / ce.l_opt - 1.0
    des = np.exp(-np.abs(x / ce.dW_des) ** ce.nu_des)
    asc = np.exp(-np.abs(x / ce.dW_asc) ** ce.nu_asc)
    out = np.where(x >= 0.0, des, asc)
    return out if out.ndim else float(out)


def pee_stiffness(ce: CEParameters) -> float:
    """K_PEE [N m^-nu_PEE] so that F_PEE·F_max is reached at ℓ_CE = (1 + ΔW_des) ℓ_opt."""
    return ce.F_PEE * ce.F_max / (ce.l_opt * (ce.dW_des + 1.0 - ce.L_PEE0)) ** ce.nu_PEE


def f_pee(l_ce, ce: CEParameters):
    """Parallel elastic force [N]."""
    stretch = np.maximum(np.asarray(l_ce, dtype=float) - ce.L_PEE0 * ce.l_opt, 0.0)
    out = pee_stiffness(ce) * stretch**ce.nu_PEE
    return out if np.ndim(out) else float(out)


def hill_constants(l_ce: float, q: float, ce: CEParameters) -> tuple[float, float]:
    """Concentric Hill constants (A_rel, B_rel) modified by activity and length (docs/model.md §2)."""
    l_a = 1.0 if l_ce < ce.l_opt else f_isom(l_ce, ce)
    a_rel = l_a * ce.A_rel0 * (1.0 + 3.0 * q) / 4.0
    b_rel = ce.B_rel0 * (3.0 + 4.0 * q) / 7.0
    return a_rel, b_rel


def f_ce_concentric(v: float, l_ce: float, q: float, ce: CEParameters) -> float:
    """CE force [N] on the concentric branch (v ≤ 0)."""
    fi = f_isom(l_ce, ce)
    a_rel, b_rel = hill_constants(l_ce, q, ce)
    return ce.F_max * ((q * fi + a_rel) / (1.0 - v / (ce.l_opt * b_rel)) - a_rel)


def v_max(ce: CEParameters) -> float:
    """Maximum shortening speed at q = 1, ℓ_CE ≤ ℓ_opt: ℓ_opt B_rel0 / A_rel0 [m/s]."""
    return ce.l_opt * ce.B_rel0 / ce.A_rel0


def see_force(l_see, l_see0: float, du_nll: float, du_l: float, df_see0: float):
    """Serial elastic force [N]: zero when slack, power law up to ℓ_nll, then linear (docs/model.md §4)."""
    l_see = np.asarray(l_see, dtype=float)
    l_nll = (1.0 + du_nll) * l_see0
    nu = du_nll / du_l
    k_nl = df_see0 / (du_nll * l_see0) ** nu
    k_l = df_see0 / (du_l * l_see0)
    stretch = np.maximum(l_see - l_see0, 0.0)
    out = np.where(l_see < l_nll, k_nl * stretch**nu, df_see0 + k_l * (l_see - l_nll))
    return out if out.ndim else float(out)
