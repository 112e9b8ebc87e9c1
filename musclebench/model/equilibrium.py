"""CE velocity from the force equilibrium F_SEE + F_SDE − F_CE − F_PEE = 0 (docs/model.md §5).

This is the plain-Python reference used for any combination (and the only path for plugins
without a compiled kernel). It uses the closed forms when the eccentric branch is a hyperbola and
the series element has the Haeufle damping form, and otherwise a bracketed root solve of the
monotone residual, so a third-party plugin only has to supply its force law.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional

from scipy.optimize import brentq

from ..kernels import _hyperbola_root
from .elements import f_isom, f_pee, hill_constants


class NoEquilibrium(Exception):
    """Raised internally when no finite velocity balances the forces."""


@dataclass(frozen=True)
class Forces:
    v: float
    q: float
    F_CE: float
    F_PEE: float
    F_SEE: float
    F_SDE: float

    @property
    def F_MTC(self) -> float:
        return self.F_SEE + self.F_SDE


def _closed_hyperbola(A, B, sign, qf, fsee, fpee, fmax, lopt, dmax, R) -> Optional[float]:
    """The closed form of docs/model.md §5 (one implementation, shared with the kernel)."""
    v, ok = _hyperbola_root(A, B, sign, qf, fsee, fpee, fmax, lopt, dmax, R)
    return v if ok else None


def ce_force(v: float, l_ce: float, q: float, comb, params) -> float:
    """F_CE [N] of the combination at velocity v (concentric core branch or eccentric plugin)."""
    ce = params.ce
    fi = f_isom(l_ce, ce)
    a_rel, b_rel = hill_constants(l_ce, q, ce)
    if v <= 0.0:
        return ce.F_max * ((q * fi + a_rel) / (1.0 - v / (ce.l_opt * b_rel)) - a_rel)
    return ce.F_max * comb.eccentric.force(v, q, fi, a_rel, b_rel, ce, params.eccentric)


def solve_velocity(l_ce: float, q: float, l_mtc: float, comb, params,
                   use_closed_form: bool = True) -> Forces:
    """The CE velocity and element forces at state (ℓ_CE, q) with v_MTC = 0.

    Raises
    ------
    NoEquilibrium
        If no finite v balances the forces (e.g. undamped beyond the eccentric asymptote).
    """
    ce, ser = params.ce, params.series
    fmax, lopt = ce.F_max, ce.l_opt
    fi = f_isom(l_ce, ce)
    qf = q * fi
    fpee = f_pee(l_ce, ce)
    fsee = comb.series.see_force(l_mtc - l_ce, ser)
    a_rel, b_rel = hill_constants(l_ce, q, ce)
    damping = comb.series.damping(ce, ser) if use_closed_form else None
    eccentric = fsee - fpee > fmax * qf
    v: Optional[float] = None
    if damping is not None:
        dmax, R = damping
        if not eccentric:
            v = _closed_hyperbola(a_rel, b_rel, -1.0, qf, fsee, fpee, fmax, lopt, dmax, R)
            if v is None:
                raise NoEquilibrium("no concentric velocity balances the forces")
        else:
            hyp = comb.eccentric.hyperbola(q, fi, a_rel, b_rel, params.eccentric)
            if hyp is not None:
                v = _closed_hyperbola(hyp[0], hyp[1], 1.0, qf, fsee, fpee, fmax, lopt, dmax, R)
                if v is None:
                    raise NoEquilibrium("no eccentric velocity balances the forces")
    if v is None:
        v = _root(l_ce, q, fsee, fpee, comb, params, eccentric, lopt * b_rel)
    fce = ce_force(v, l_ce, q, comb, params)
    fsde = comb.series.sde_force(-v, fce + fpee, ce, ser)
    return Forces(v=v, q=q, F_CE=fce, F_PEE=fpee, F_SEE=fsee, F_SDE=fsde)


def _root(l_ce, q, fsee, fpee, comb, params, eccentric, scale) -> float:
    ce, ser = params.ce, params.series

    def g(v: float) -> float:
        fce = ce_force(v, l_ce, q, comb, params)
        return fsee + comb.series.sde_force(-v, fce + fpee, ce, ser) - fce - fpee

    step = max(scale, 1e-12) * 1e-3
    direction = 1.0 if eccentric else -1.0
    near = 0.0
    for _ in range(80):
        far = direction * step
        try:
            gf = g(far)
        except (OverflowError, ZeroDivisionError, ValueError):
            gf = math.nan
        if math.isfinite(gf) and (gf < 0.0 if eccentric else gf > 0.0):
            lo, hi = (near, far) if eccentric else (far, near)
            return brentq(g, lo, hi, xtol=1e-16, rtol=4.5e-15, maxiter=200)
        if not math.isfinite(gf):
            break
        near = far
        step *= 2.0
    raise NoEquilibrium(
        f"no finite {'lengthening' if eccentric else 'shortening'} velocity balances the forces"
    )
