"""The verdict of a ranking: which sub-model of each role the data favour, and how strongly.

For each role (activation, eccentric, series) the Akaike weights of the combinations are summed
per sub-model: the weight of the evidence that the sub-model belongs to the best combination
(Burnham & Anderson 2002, §4.2). The verdict uses the weights of the criterion corrected for
autocorrelated residuals (``weight_eff``, docs/fitting.md); the naive sums are given beside
them. A role is *decided* when one sub-model holds at least ``DECIDED`` of the summed weight;
otherwise the verdict says that the data cannot decide, and between which.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Optional, Sequence

ROLES = ("activation", "eccentric", "series")
#: Summed corrected Akaike weight at which a role counts as decided.
DECIDED = 0.95


@dataclass
class RoleVerdict:
    """The evidence for the sub-models of one role."""

    role: str
    weights: dict[str, float]        # sub-model -> summed corrected Akaike weight
    naive_weights: dict[str, float]  # sub-model -> summed naive Akaike weight
    favoured: str                    # the sub-model with the largest corrected weight
    decided: bool
    bootstrap: dict[str, float] = field(default_factory=dict)  # sub-model -> win frequency
    replicates: int = 0

    def sentence(self) -> str:
        w = self.weights[self.favoured]
        naive = self.naive_weights.get(self.favoured, 0.0)
        if len(self.weights) == 1:
            return f"{self.role}: only {self.favoured} was compared"
        boot = ""
        if self.replicates:
            freq = ", ".join(f"{n} {v:.2f}" for n, v in self.bootstrap.items())
            boot = f"; bootstrap wins in {self.replicates} replicates: {freq or 'none'}"
        if self.decided:
            return (f"{self.role}: {self.favoured} is favoured (summed corrected Akaike weight "
                    f"{w:.3g}; naive {naive:.3g}{boot})")
        ranked = sorted(self.weights.items(), key=lambda kv: -kv[1])
        listed = ", ".join(f"{n} ({v:.2g})" for n, v in ranked if v >= 0.01) or ranked[0][0]
        why = f"none reaches {DECIDED}"
        if w >= DECIDED:  # decided by the weights, overturned by the bootstrap
            why = f"{self.favoured} holds {w:.3g} of the weight but wins fewer than {DECIDED} " \
                  "of the bootstrap replicates"
        return (f"{self.role}: the data cannot decide between {listed} (summed corrected "
                f"Akaike weights; {why}{boot})")


@dataclass
class Verdict:
    """Per-role verdicts of one ranking and the basis they rest on."""

    roles: list[RoleVerdict] = field(default_factory=list)
    n_eff: float = math.nan
    n: int = 0
    cv_best: Optional[str] = None     # the combination cross-validation ranks first
    cv_agrees: dict[str, bool] = field(default_factory=dict)  # role -> CV best has favoured
    replicates: int = 0               # bootstrap replicates (0: not run)

    def sentences(self) -> list[str]:
        out = [r.sentence() for r in self.roles]
        if self.roles:
            out.append(f"evidence: AIC with the likelihood counted for N_eff = {self.n_eff:.0f} "
                       f"effective of N = {self.n} points (residual autocorrelation)")
            if self.cv_best is None:
                out.append("cross-validation not run (--cv)")
            else:
                agree = [r for r, a in self.cv_agrees.items() if a]
                differ = [r for r, a in self.cv_agrees.items() if not a]
                s = f"leave-one-length-out cross-validation ranks {self.cv_best} first"
                if differ:
                    s += f": it disagrees with the weights on {', '.join(differ)}"
                elif agree:
                    s += ", in agreement with the weights on every role"
                out.append(s)
            if self.replicates == 0:
                out.append("bootstrap of the verdict not run (--bootstrap N)")
        return out

    def to_dict(self) -> dict[str, Any]:
        return {
            "basis": "summed Akaike weights of AIC_eff (residual autocorrelation corrected)",
            "decided_at": DECIDED,
            "n_eff": self.n_eff if math.isfinite(self.n_eff) else None,
            "n": self.n,
            "cv_best": self.cv_best,
            "roles": {r.role: {"favoured": r.favoured, "decided": r.decided,
                               "weights": r.weights, "naive_weights": r.naive_weights,
                               "bootstrap": r.bootstrap or None}
                      for r in self.roles},
            "sentences": self.sentences(),
        }


def verdict(rows: Sequence[dict[str, Any]],
            cv_rows: Optional[Sequence[dict[str, Any]]] = None, boot: Any = None) -> Verdict:
    """The verdict of ranking rows (:func:`musclebench.comparison.rank_rows`), with the rows of
    a cross-validation (:meth:`musclebench.crossval.CVResult.rows`) and a bootstrap
    (:class:`musclebench.bootstrap.BootstrapResult`) if they were run. With a bootstrap a role
    is decided only if its favoured sub-model also wins at least ``DECIDED`` of the
    replicates."""
    ok = [r for r in rows if r["status"] == "ok"]
    if not ok:
        return Verdict()
    out = Verdict(n_eff=ok[0]["n_eff"] if ok[0]["n_eff"] is not None else math.nan,
                  n=int(ok[0]["n"]))
    for role in ROLES:
        w: dict[str, float] = {}
        naive: dict[str, float] = {}
        for r in ok:
            w[r[role]] = w.get(r[role], 0.0) + float(r["weight_eff"])
            naive[r[role]] = naive.get(r[role], 0.0) + float(r["akaike_weight"])
        favoured = max(sorted(w), key=lambda n: w[n])
        rv = RoleVerdict(role, w, naive, favoured, w[favoured] >= DECIDED)
        if boot is not None and boot.n:
            rv.bootstrap = boot.frequencies(role)
            rv.replicates = boot.n
            out.replicates = boot.n
            rv.decided = rv.decided and rv.bootstrap.get(favoured, 0.0) >= DECIDED
        out.roles.append(rv)
    if cv_rows and cv_rows[0].get("cv_rank"):
        out.cv_best = cv_rows[0]["combination"]
        parts = dict(zip(ROLES, out.cv_best.split("/")))
        out.cv_agrees = {r.role: parts[r.role] == r.favoured for r in out.roles
                         if len(r.weights) > 1}
    return out
