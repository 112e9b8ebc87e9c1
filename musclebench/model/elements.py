"""Element laws of the core model (docs/model.md §2): force–length, PEE, concentric Hill hyperbola.

These laws are shared by every combination. They are written once, as plain scalar functions
(``math`` only, parameters reached by name), and the kernel compiler composes them with the
three sub-models of a combination exactly like a plugin's laws. Called directly they run as
ordinary Python on floats, with ``ce`` either a :class:`CEParameters` instance or the kernel's
parameter tuple.

References: Haeufle et al. (2014) J Biomech 47:1531; Günther et al. (2007) Biol Cybern 97:63;
van Soest & Bobbert (1993) Biol Cybern 69:195.
"""
from __future__ import annotations

import math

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


def power(x: float, n: float) -> float:
    """``x**n`` for ``x >= 0``; the exponents of the presets (1.5, 2, 2.5, 3, 4) avoid ``pow``.

    A helper for laws: the kernel compiler compiles it together with any law that calls it.
    """
    if n == 2.0:
        return x * x
    if n == 3.0:
        return x * x * x
    if n == 4.0:
        y = x * x
        return y * y
    if n == 2.5:
        return x * x * math.sqrt(x)
    if n == 1.5:
        return x * math.sqrt(x)
    return x**n


def f_isom(l_ce: float, ce) -> float:
    """Normalised isometric force–length relation F_isom(ℓ_CE) in [0, 1]."""
    x = l_ce / ce.l_opt - 1.0
    if x >= 0.0:
        return math.exp(-power(abs(x / ce.dW_des), ce.nu_des))
    return math.exp(-power(abs(x / ce.dW_asc), ce.nu_asc))


def pee_stiffness(ce) -> float:
    """K_PEE [N m^-nu_PEE] so that F_PEE·F_max is reached at ℓ_CE = (1 + ΔW_des) ℓ_opt."""
    return ce.F_PEE * ce.F_max / power(ce.l_opt * (ce.dW_des + 1.0 - ce.L_PEE0), ce.nu_PEE)


def f_pee(l_ce: float, ce) -> float:
    """Parallel elastic force [N]: K_PEE (ℓ_CE − ℓ_PEE0)^ν_PEE beyond ℓ_PEE0 = L_PEE0 ℓ_opt."""
    stretch = l_ce - ce.L_PEE0 * ce.l_opt
    if stretch <= 0.0:
        return 0.0
    return pee_stiffness(ce) * power(stretch, ce.nu_PEE)


def hill_constants(l_ce: float, q: float, ce) -> tuple[float, float]:
    """Concentric Hill constants (A_rel, B_rel [1/s]) modified by activity and length."""
    l_a = 1.0 if l_ce < ce.l_opt else f_isom(l_ce, ce)
    a_rel = l_a * ce.A_rel0 * (1.0 + 3.0 * q) / 4.0
    b_rel = ce.B_rel0 * (3.0 + 4.0 * q) / 7.0
    return a_rel, b_rel


def hyperbola_force(v: float, qf: float, a_rel: float, b_rel: float, l_opt: float) -> float:
    """Normalised CE force F/F_max on the Hill hyperbola (A, B) through (0, q F_isom)."""
    return (qf + a_rel) / (1.0 - v / (l_opt * b_rel)) - a_rel


def f_ce_concentric(v: float, l_ce: float, q: float, ce) -> float:
    """CE force [N] on the concentric branch (v ≤ 0)."""
    a_rel, b_rel = hill_constants(l_ce, q, ce)
    return ce.F_max * hyperbola_force(v, q * f_isom(l_ce, ce), a_rel, b_rel, ce.l_opt)


def v_max(ce) -> float:
    """Maximum shortening speed at q = 1, ℓ_CE ≤ ℓ_opt: ℓ_opt B_rel0 / A_rel0 [m/s]."""
    return ce.l_opt * ce.B_rel0 / ce.A_rel0


#: The core laws the kernel compiler binds into every combination kernel, by kernel name.
CORE_LAWS = {"f_isom": f_isom, "f_pee": f_pee, "hill_constants": hill_constants}
