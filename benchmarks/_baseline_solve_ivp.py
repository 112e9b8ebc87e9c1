"""Independent baseline for the benchmark: the MODEL.md muscle–tendon model, written plainly.

A straightforward implementation of one isometric contraction experiment (ICE) with
``scipy.integrate.solve_ivp`` and a plain-Python right-hand side, written from
``/work/shared/MODEL.md`` alone. It imports nothing from musclebench, so it serves two purposes in
``bench_simulate.py``:

* a speed baseline ("what you would write without musclebench"), timed at an rtol at which its
  error against the tight reference is comparable to musclebench's, and
* an independent correctness cross-check (max |ΔF_MTC| between the two implementations).

Implementation choices (all from MODEL.md):

* initial state: static equilibrium F_SEE(ℓ_MTC − ℓ_CE) = F_max q(0) F_isom(ℓ_CE) + F_PEE(ℓ_CE)
  by ``scipy.optimize.brentq`` on (1e-9 ℓ_opt, ℓ_MTC − ℓ_SEE0]  (§6);
* integration piecewise on [0, t_on], [t_on, t_off], [t_off, t_end] (σ constant on each), dense
  output evaluated at the sample times (§6);
* CE velocity: closed-form root of the quadratic of §5 for hyperbolic branches with damping
  (written in the cancellation-free form v = 2 C0 / (−C1 ± √D), algebraically identical),
  the undamped hyperbola formula of §5, and ``brentq`` on the monotone residual g(v) for the
  exponential branch (§5 "safeguarded scalar root solve").
* ill-posed states (no finite v, §5) raise :class:`BaselineIllPosed`.
"""
from __future__ import annotations

import math
from typing import Mapping, Sequence

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

#: Piglet parameter card, MODEL.md §7 (core, eccentric, series, Zajac, Hatze).
PIGLET: dict[str, float] = dict(
    F_max=30.0, l_opt=0.015, dW_des=0.14, nu_des=3.0, dW_asc=0.57, nu_asc=4.0,
    A_rel0=0.1, B_rel0=1.0, S_e=2.0, F_e=1.8, L_PEE0=0.9, nu_PEE=2.5, F_PEE=1.0,
    l_SEE0=0.045, dU_nll=0.1825, dU_l=0.073, dF_SEE0=60.0, D_SE=0.3, R_SE=0.01,
    zajac_q0=1e-4, zajac_tau=0.025, zajac_beta=0.5,
    hatze_m=11.3, hatze_c=1.373e-4, hatze_eta=5.27e4, hatze_k=2.9, hatze_nu=3.0, hatze_q0=0.005,
)

#: MTC lengths of the eight piglet ICEs [m] (MODEL.md §7).
LENGTHS = (0.0523, 0.0541, 0.0560, 0.0578, 0.0615, 0.0633, 0.0664, 0.0677)


class BaselineIllPosed(Exception):
    """No finite CE velocity balances the forces (undamped beyond the eccentric asymptote)."""

    def __init__(self, msg: str, t: float = math.nan):
        super().__init__(msg)
        self.t = t


class BaselineBudget(Exception):
    """The right-hand side was called more often than allowed (stiff case)."""


class BaselineModel:
    """One combination (activation, eccentric, series) of the MODEL.md model.

    activation: "hatze" | "zajac"; eccentric: "haeufle2014" | "exponential";
    series: "haeufle2014" | "constant-damping" | "undamped".
    """

    def __init__(self, activation: str, eccentric: str, series: str,
                 params: Mapping[str, float] = PIGLET):
        if activation not in ("hatze", "zajac"):
            raise ValueError(activation)
        if eccentric not in ("haeufle2014", "exponential"):
            raise ValueError(eccentric)
        if series not in ("haeufle2014", "constant-damping", "undamped"):
            raise ValueError(series)
        self.activation, self.eccentric, self.series = activation, eccentric, series
        p = dict(params)
        self.p = p
        self.fmax = p["F_max"]
        self.lopt = p["l_opt"]
        # PEE
        self.l_pee0 = p["L_PEE0"] * p["l_opt"]
        self.k_pee = p["F_PEE"] * p["F_max"] / (p["l_opt"] * (p["dW_des"] + 1.0 - p["L_PEE0"])) ** p["nu_PEE"]
        # SEE
        self.l_see0 = p["l_SEE0"]
        self.l_nll = (1.0 + p["dU_nll"]) * p["l_SEE0"]
        self.nu_see = p["dU_nll"] / p["dU_l"]
        self.k_nl = p["dF_SEE0"] / (p["dU_nll"] * p["l_SEE0"]) ** self.nu_see
        self.k_l = p["dF_SEE0"] / (p["dU_l"] * p["l_SEE0"])
        # SDE
        d_max = p["D_SE"] * p["F_max"] * p["A_rel0"] / (p["l_opt"] * p["B_rel0"])
        if series == "haeufle2014":
            self.dmax, self.R = d_max, p["R_SE"]
        elif series == "constant-damping":
            self.dmax, self.R = d_max, 1.0
        else:
            self.dmax, self.R = 0.0, 1.0
        self.n_rhs = 0
        self.max_rhs = None

    # ---- element laws (MODEL.md §2, §4) -------------------------------------------------------
    def f_isom(self, l: float) -> float:
        p = self.p
        x = l / self.lopt - 1.0
        if x >= 0.0:
            return math.exp(-abs(x / p["dW_des"]) ** p["nu_des"])
        return math.exp(-abs(x / p["dW_asc"]) ** p["nu_asc"])

    def f_pee(self, l: float) -> float:
        if l < self.l_pee0:
            return 0.0
        return self.k_pee * (l - self.l_pee0) ** self.p["nu_PEE"]

    def f_see(self, l_see: float) -> float:
        if l_see <= self.l_see0:
            return 0.0
        if l_see < self.l_nll:
            return self.k_nl * (l_see - self.l_see0) ** self.nu_see
        return self.p["dF_SEE0"] + self.k_l * (l_see - self.l_nll)

    # ---- activation (MODEL.md §6) ------------------------------------------------------------
    def x0(self) -> float:
        return 0.0 if self.activation == "hatze" else self.p["zajac_q0"]

    def q_of(self, x: float, l: float) -> float:
        p = self.p
        if self.activation == "zajac":
            return x
        rel = l / self.lopt
        rho = p["hatze_c"] * p["hatze_eta"] * (p["hatze_k"] - 1.0) / (p["hatze_k"] - rel) * rel
        g = (rho * max(x, 0.0)) ** p["hatze_nu"]
        return (p["hatze_q0"] + g) / (1.0 + g)

    def dx(self, x: float, sigma: float) -> float:
        p = self.p
        if self.activation == "hatze":
            return p["hatze_m"] * (sigma - x)
        q0, tau, beta = p["zajac_q0"], p["zajac_tau"], p["zajac_beta"]
        return (sigma - sigma * (1.0 - beta) * (x - q0) - beta * (x - q0)) / tau

    # ---- CE velocity from the force equilibrium (MODEL.md §5) --------------------------------
    def velocity(self, l: float, q: float, l_mtc: float):
        """(v, F_CE, F_PEE, F_SEE, F_SDE) with v_MTC = 0."""
        p = self.p
        fmax, lopt, dmax, R = self.fmax, self.lopt, self.dmax, self.R
        fi = self.f_isom(l)
        qf = q * fi
        fpee = self.f_pee(l)
        fsee = self.f_see(l_mtc - l)
        la = 1.0 if l < lopt else fi
        A = la * p["A_rel0"] * (1.0 + 3.0 * q) / 4.0
        B = p["B_rel0"] * (3.0 + 4.0 * q) / 7.0
        eccentric = fsee - fpee > fmax * qf
        if not eccentric:
            v = self._hyperbola(A, B, -1.0, qf, fsee, fpee)
            fce = fmax * ((qf + A) / (1.0 - v / (lopt * B)) - A)
        elif self.eccentric == "haeufle2014":
            Ae = -p["F_e"] * qf
            Be = qf * (1.0 - p["F_e"]) / (qf + A) * B / p["S_e"]
            v = self._hyperbola(Ae, Be, 1.0, qf, fsee, fpee)
            fce = fmax * ((qf + Ae) / (1.0 - v / (lopt * Be)) - Ae)
        else:
            Fe = p["F_e"]
            ve = qf * (Fe - 1.0) * lopt * B / (p["S_e"] * (qf + A))

            def fce_of(v):
                return fmax * qf * (Fe - (Fe - 1.0) * math.exp(-v / ve))

            def g(v):
                f = fce_of(v)
                return fsee - dmax * ((1.0 - R) * (f + fpee) / fmax + R) * v - f - fpee

            if dmax == 0.0 and fsee - fpee >= Fe * fmax * qf:
                raise BaselineIllPosed("beyond the eccentric asymptote (exponential, undamped)")
            hi = ve
            for _ in range(200):
                if g(hi) < 0.0:
                    break
                hi *= 2.0
            else:
                raise BaselineIllPosed("no finite eccentric velocity (exponential)")
            v = brentq(g, 0.0, hi, xtol=1e-16, rtol=8.9e-16, maxiter=200)
            fce = fce_of(v)
        fsde = -dmax * ((1.0 - R) * (fce + fpee) / fmax + R) * v
        return v, fce, fpee, fsee, fsde

    def _hyperbola(self, A, B, sign, qf, fsee, fpee) -> float:
        fmax, lopt, dmax, R = self.fmax, self.lopt, self.dmax, self.R
        if dmax == 0.0:
            ft = (fsee - fpee) / fmax
            # concentric: F_t + A > 0 always holds; eccentric: F_t must stay below F_e q F_isom
            if (sign < 0 and ft + A <= 0.0) or (sign > 0 and ft + A >= 0.0):
                raise BaselineIllPosed("beyond the eccentric asymptote (hyperbola, undamped)")
            return lopt * B * (1.0 - (qf + A) / (ft + A))
        fp = fpee / fmax
        D0 = lopt * B * dmax * (R + (1.0 - R) * (qf + fp))
        C2 = dmax * (R - (A - fp) * (1.0 - R))
        C1 = -D0 - fsee + fpee - fmax * A
        C0 = lopt * B * (fsee - fpee - fmax * qf)
        disc = C1 * C1 - 4.0 * C2 * C0
        if disc < 0.0:
            raise BaselineIllPosed("negative discriminant")
        sq = math.sqrt(disc)
        # (−C1 ∓ sq)/(2 C2) rewritten as 2 C0/(−C1 ± sq): no cancellation, no 0/0 when C2 → 0.
        den = -C1 + sq if sign < 0 else -C1 - sq
        if den == 0.0:
            raise BaselineIllPosed("degenerate quadratic")
        return 2.0 * C0 / den

    # ---- ICE ---------------------------------------------------------------------------------
    def initial_length(self, l_mtc: float) -> float:
        x0 = self.x0()

        def h(l):
            return (self.f_see(l_mtc - l) - self.fmax * self.q_of(x0, l) * self.f_isom(l)
                    - self.f_pee(l))

        return brentq(h, 1e-9 * self.lopt, l_mtc - self.l_see0, xtol=1e-16, rtol=8.9e-16,
                      maxiter=500)

    def simulate(self, l_mtc: float, times: Sequence[float], t_on: float = 0.1,
                 t_off: float = 1.1, t_end: float = 1.5, rtol: float = 1e-8,
                 atol: tuple[float, float] | None = None, method: str = "RK45",
                 max_rhs: int | None = None) -> dict:
        """Simulate one ICE; returns dict(F_MTC=array, l_CE=array, n_steps=int, n_rhs=int).

        ``atol`` defaults to (0.1 rtol ℓ_opt, 0.1 rtol) for (ℓ_CE [m], activation state).
        Raises BaselineIllPosed or BaselineBudget.
        """
        times = np.asarray(times, dtype=float)
        if atol is None:
            atol = (0.1 * rtol * self.lopt, 0.1 * rtol)
        self.n_rhs = 0
        self.max_rhs = max_rhs
        y = np.array([self.initial_length(l_mtc), self.x0()])
        ys = np.empty((times.size, 2))
        ys[times <= 0.0] = y
        n_steps = 0
        bounds = (0.0, t_on, t_off, t_end)

        def rhs(t, yy, sigma):
            self.n_rhs += 1
            if self.max_rhs is not None and self.n_rhs > self.max_rhs:
                raise BaselineBudget(f"more than {self.max_rhs} RHS evaluations by t = {t:.6g} s")
            l, x = yy[0], yy[1]
            try:
                v = self.velocity(l, self.q_of(x, l), l_mtc)[0]
            except BaselineIllPosed as exc:
                if method in ("Radau", "BDF"):
                    # a Newton iterate beyond the asymptote: NaN makes the implicit solver
                    # shrink its step (an accepted state without equilibrium fails below)
                    return [math.nan, math.nan]
                exc.t = t
                raise
            return [v, self.dx(x, sigma)]

        for seg in range(3):
            t0, t1 = bounds[seg], bounds[seg + 1]
            if t1 <= t0:
                continue
            sigma = 1.0 if seg == 1 else 0.0
            sol = solve_ivp(rhs, (t0, t1), y, method=method, rtol=rtol, atol=np.array(atol),
                            dense_output=True, args=(sigma,), first_step=1e-5)
            if sol.status != 0:
                raise RuntimeError(f"solve_ivp failed on [{t0}, {t1}]: {sol.message}")
            n_steps += sol.t.size - 1
            mask = (times > t0) & (times <= t1)
            if mask.any():
                ys[mask] = sol.sol(times[mask]).T
            y = sol.y[:, -1]
        F = np.empty(times.size)
        for i in range(times.size):
            l, x = ys[i]
            try:
                v, fce, fpee, fsee, fsde = self.velocity(l, self.q_of(x, l), l_mtc)
            except BaselineIllPosed as exc:
                exc.t = float(times[i])
                raise
            F[i] = fsee + fsde
        return dict(F_MTC=F, l_CE=ys[:, 0], state=ys[:, 1], n_steps=n_steps, n_rhs=self.n_rhs)


if __name__ == "__main__":  # quick self-check against MODEL.md §8
    t = np.arange(1501) * 1e-3
    for act, ref in (("hatze", (3.185, 6.638, 11.736, 17.445, 27.403, 29.344, 32.944, 38.291)),
                     ("zajac", (3.525, 7.032, 12.154, 17.853, 27.683, 29.527, 33.002, 38.336))):
        m = BaselineModel(act, "haeufle2014", "haeufle2014")
        got = [m.simulate(L, t, rtol=1e-9)["F_MTC"][1090] for L in LENGTHS]
        print(act, " ".join(f"{g:.3f}" for g in got),
              "max dev from MODEL.md §8: %.2g N" % max(abs(g - r) for g, r in zip(got, ref)))
