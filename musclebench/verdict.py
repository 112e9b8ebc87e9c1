"""The verdict of a ranking: which sub-model of each role the data favour, and how strongly.

For each role (activation, eccentric, series) the Akaike weights of the combinations are summed
per sub-model: the weight of the evidence that the sub-model belongs to the best combination
(Burnham & Anderson 2002, §4.2). The verdict uses the weights of the criterion corrected for
autocorrelated residuals (``weight_eff``, docs/fitting.md; the naive ones, said so, where no
effective sample size is known); the naive sums are given beside them. Each role's sums rest on
the best fit of each of its sub-models (:func:`relied_on`); one whose best SSE fewer than
``AGREE`` converged starts reached (or all of its starts, when the run allowed fewer) is named,
since more starts may still lower it. A role is *decided* when one sub-model holds at least
``DECIDED`` of the summed weight; otherwise the verdict says that the data cannot decide, and
between which.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping, Optional, Sequence

from .fit.defaults import AGREE

ROLES = ("activation", "eccentric", "series")
#: Summed corrected Akaike weight at which a role counts as decided.
DECIDED = 0.95


def relied_on(rows: Sequence[Mapping[str, Any]]) -> dict[str, list[str]]:
    """The fits the verdict rests on: for every role, the best successful fit (the first in
    the ranking's order) of each of its sub-models, whose weight dominates that sub-model's
    sum. ``{combination: ["activation hatze", "series undamped", ...]}`` (what it is the best
    of), in ranking order."""
    out: dict[str, list[str]] = {}
    for role in ROLES:
        seen: set[str] = set()
        for r in rows:
            if r["status"] == "ok" and r[role] not in seen:
                seen.add(r[role])
                out.setdefault(r["combination"], []).append(f"{role} {r[role]}")
    order = [r["combination"] for r in rows if r["combination"] in out]
    return {c: out[c] for c in order}


def _converged(row: Mapping[str, Any]) -> Optional[tuple[int, int]]:
    """(converged starts at the best, starts) of a ranking row (``converged_at_best``, "n/m");
    ``None`` if the row does not say."""
    text = row.get("converged_at_best")
    if not text:
        return None
    n, m = str(text).split("/")
    return int(n), int(m)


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
    #: the best fits of this role's sub-models with fewer than ``AGREE`` converged starts at
    #: their best SSE: (sub-model, combination, "converged/starts")
    unconverged: list[tuple[str, str, str]] = field(default_factory=list)
    basis: str = "corrected"  # "naive": no effective sample size, the naive weights
    agree: int = AGREE  # converged starts at the best that count as converged surely

    def sentence(self) -> str:
        return self._decision() + self._convergence()

    def _convergence(self) -> str:
        if not self.unconverged:
            return ""
        fits = ", ".join(f"{c} for {s} ({n} converged starts)" for s, c, n in self.unconverged)
        return (f"; not converged as surely as the verdict needs ({self.agree} converged "
                f"starts at the best SSE): {fits}, whose optimum more starts (--max-starts) "
                "may still lower")

    def _decision(self) -> str:
        w = self.weights[self.favoured]
        naive = self.naive_weights.get(self.favoured, 0.0)
        kind = "corrected" if self.basis == "corrected" else "naive (no N_eff)"
        if len(self.weights) == 1:
            return f"{self.role}: only {self.favoured} was compared"
        boot = ""
        if self.replicates:
            freq = ", ".join(f"{n} {v:.2f}" for n, v in self.bootstrap.items())
            boot = f"; bootstrap wins in {self.replicates} replicates: {freq or 'none'}"
        if self.decided:
            return (f"{self.role}: {self.favoured} is favoured (summed {kind} Akaike weight "
                    f"{w:.3g}; naive {naive:.3g}{boot})")
        ranked = sorted(self.weights.items(), key=lambda kv: -kv[1])
        listed = ", ".join(f"{n} ({v:.2g})" for n, v in ranked if v >= 0.01) or ranked[0][0]
        why = f"none reaches {DECIDED}"
        if w >= DECIDED:  # decided by the weights, overturned by the bootstrap
            why = f"{self.favoured} holds {w:.3g} of the weight but wins fewer than {DECIDED} " \
                  "of the bootstrap replicates"
        return (f"{self.role}: the data cannot decide between {listed} (summed {kind} "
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
    agree: int = AGREE                # converged starts at the best a relied-on fit needs
    behind: list[str] = field(default_factory=list)  # fits stopped far behind (not refined)

    def sentences(self) -> list[str]:
        out = [r.sentence() for r in self.roles]
        if self.roles and math.isfinite(self.n_eff):
            out.append(f"evidence: AIC with the likelihood counted for N_eff = {self.n_eff:.0f} "
                       f"effective of N = {self.n} points (residual autocorrelation)")
        elif self.roles:
            out.append(f"evidence: the naive AIC of N = {self.n} points (no effective sample "
                       "size of the residuals is known)")
        if self.roles:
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
            if self.behind:
                out.append(f"{len(self.behind)} fit{'s' if len(self.behind) > 1 else ''} far "
                           f"behind after the first round {'were' if len(self.behind) > 1 else 'was'} "
                           f"not refined ({', '.join(self.behind)}): their weights, already below "
                           "e^-5 of the best's, are upper bounds; none is the best of a sub-model "
                           "(--exhaustive refines them)")
        return out

    def to_dict(self) -> dict[str, Any]:
        return {
            "basis": ("summed Akaike weights of AIC_eff (residual autocorrelation corrected)"
                      if math.isfinite(self.n_eff) or not self.roles else
                      "summed Akaike weights of the naive AIC (no effective sample size)"),
            "agree": self.agree,
            "decided_at": DECIDED,
            "n_eff": self.n_eff if math.isfinite(self.n_eff) else None,
            "n": self.n,
            "cv_best": self.cv_best,
            "roles": {r.role: {"favoured": r.favoured, "decided": r.decided,
                               "weights": r.weights, "naive_weights": r.naive_weights,
                               "bootstrap": r.bootstrap or None,
                               "unconverged": [{"sub_model": sm, "combination": c,
                                                "converged_at_best": n}
                                               for sm, c, n in r.unconverged]}
                      for r in self.roles},
            "behind": list(self.behind),
            "sentences": self.sentences(),
        }


def verdict(rows: Sequence[dict[str, Any]],
            cv_rows: Optional[Sequence[dict[str, Any]]] = None, boot: Any = None,
            agree: int = AGREE) -> Verdict:
    """The verdict of ranking rows (:func:`musclebench.comparison.rank_rows`), with the rows of
    a cross-validation (:meth:`musclebench.crossval.CVResult.rows`) and a bootstrap
    (:class:`musclebench.bootstrap.BootstrapResult`) if they were run. With a bootstrap a role
    is decided only if its favoured sub-model also wins at least ``DECIDED`` of the
    replicates. ``agree``: the converged starts at its best SSE below which a fit the verdict
    rests on is named (``AGREE``; a comparison whose budget ``max_starts`` is smaller passes
    that, the most it could reach)."""
    ok = [r for r in rows if r["status"] == "ok"]
    if not ok:
        return Verdict()
    out = Verdict(n_eff=ok[0]["n_eff"] if ok[0]["n_eff"] is not None else math.nan,
                  n=int(ok[0]["n"]), agree=int(agree),
                  behind=[r["combination"] for r in ok if r.get("budget") == "behind"])
    corrected = math.isfinite(out.n_eff)  # rank_rows: every row has N_eff, or none has
    key = "weight_eff" if corrected else "akaike_weight"
    relied = relied_on(ok)
    for role in ROLES:
        w: dict[str, float] = {}
        naive: dict[str, float] = {}
        for r in ok:
            w[r[role]] = w.get(r[role], 0.0) + float(r[key])
            naive[r[role]] = naive.get(r[role], 0.0) + float(r["akaike_weight"])
        favoured = max(sorted(w), key=lambda n: w[n])
        rv = RoleVerdict(role, w, naive, favoured, w[favoured] >= DECIDED,
                         basis="corrected" if corrected else "naive", agree=int(agree))
        if len(w) > 1:
            for r in ok:
                if f"{role} {r[role]}" in relied.get(r["combination"], ()):
                    conv = _converged(r)
                    if conv is not None and conv[0] < agree:
                        rv.unconverged.append((r[role], r["combination"],
                                               f"{conv[0]}/{conv[1]}"))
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
