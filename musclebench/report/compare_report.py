"""Write the output directory of ``musclebench compare --output DIR``.

Files (each written atomically): ``ranking.csv``, ``ranking.json`` (ranking, every fit,
objective, provenance: versions, dataset hash, seed and settings), ``parameters.csv``,
``figures/<combination>.<fmt>`` (per trial: data, the model on a dense grid, rise and
relaxation zooms, residuals; the truth on a synthetic dataset), ``figures/overlay.<fmt>`` (the
top three combinations of the ranking, by its criterion, on the same data),
``figures/ranking.<fmt>``,
``figures/waterfall.<fmt>`` and ``report.md`` tying them together; ``<fmt>`` is ``png``,
``svg`` or ``pdf`` (``--figure-format``). ``fits/`` holds one JSON per finished fit (written
during the run; used by ``--resume``).
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Optional, Sequence

from ..comparison import PARAMETER_COLUMNS
from ..fit.optimise import STATIONARY_RTOL, STOPS
from ..errors import MusclebenchError
from ..model.combination import Combination
from .curves import dense_curves, truth_curves
from .figures import (FORMATS, check_format, fit_figure, overlay_figure, ranking_figure, save,
                      waterfall_figure)
from ..files import atomic_write, format_csv, safe_filename


#: How many of the best combinations (in the ranking's order: AIC_eff) the overlay figure shows.
OVERLAY_TOP = 3


def write_compare_outputs(ranking, dataset, combos: dict[str, Combination], output,
                          figure_format: str = "png") -> Path:
    """Write every result file of a comparison to ``output``; returns the report path.
    ``figure_format``: ``png`` (default), ``svg`` or ``pdf`` for every figure."""
    fmt = check_format(figure_format)
    out = Path(output)
    ranking.to_csv(out / "ranking.csv")
    ranking.to_json(out / "ranking.json")
    if ranking.cv is not None:
        atomic_write(out / "cv.csv", format_csv(ranking.cv.rows(), CV_COLUMNS))
    if ranking.subsets is not None:
        from ..subsets import SUBSET_COLUMNS

        atomic_write(out / "subsets.csv", format_csv(ranking.subsets.rows(), SUBSET_COLUMNS))
    atomic_write(out / "parameters.csv", format_csv(
        ranking.parameter_rows(), PARAMETER_COLUMNS))
    figs = out / "figures"
    fig_names: dict[str, str] = {}
    notes: list[str] = []
    truth = None
    if getattr(dataset, "synthetic", False) and getattr(dataset, "truth", None) is not None:
        try:
            truth = truth_curves(dataset, combination=combos.get(dataset.truth.combination))
        except MusclebenchError as exc:
            notes.append(f"The truth ({dataset.truth.combination}) could not be simulated "
                         f"and is not drawn: {exc}")
    curves_of: dict[str, list] = {}
    for row in ranking.rows:
        res = ranking.results[row["combination"]]
        if not res.ok:
            continue
        try:
            curves = dense_curves(dataset, combos[res.combination], ranking.settings, res)
            curves_of[res.combination] = curves
        except MusclebenchError as exc:
            curves = [None] * len(dataset.trials)
            notes.append(f"{res.combination}: the model curves could not be simulated: {exc}")
        path = figs / f"{safe_filename(res.combination)}.{fmt}"
        save(fit_figure(dataset, curves, f"{res.combination}  (RMSE {res.rmse:.4g} N)",
                        truth=truth), path)
        fig_names[res.combination] = path.name
    keep = set(fig_names.values())
    overlay = None
    top = [r for r in ranking.rows if r["status"] == "ok"][:OVERLAY_TOP]
    top = [r for r in top if r["combination"] in curves_of]  # those that could be drawn
    if len(top) >= 2:
        entries = [(r["combination"], overlay_label(r), curves_of[r["combination"]])
                   for r in top]
        save(overlay_figure(dataset, entries, truth=truth,
                            title=f"The top {len(top)} combinations on {dataset.name}"),
             figs / f"overlay.{fmt}")
        overlay = f"overlay.{fmt}"
        keep.add(overlay)
    if any(r["status"] == "ok" for r in ranking.rows):
        for name, fig in (("ranking", ranking_figure(ranking.rows, ranking.criterion)),
                          ("waterfall", waterfall_figure(
                              [ranking.results[r["combination"]] for r in ranking.rows]))):
            save(fig, figs / f"{name}.{fmt}")
            keep.add(f"{name}.{fmt}")
    for ext in FORMATS:  # figures of an earlier run that this report does not show
        for stale in figs.glob(f"*.{ext}"):
            if stale.name not in keep:
                try:
                    stale.unlink()
                except OSError:
                    pass
    report = out / "report.md"
    atomic_write(report, render_markdown(ranking, dataset, fig_names, fmt, overlay=overlay,
                                         top=[r["combination"] for r in top],
                                         truth=truth is not None, notes=notes))
    return report


def overlay_label(row) -> str:
    """The overlay figure's legend entry of a ranking row: name and ΔAIC_eff (ΔAIC when the
    corrected criterion is not available)."""
    if row.get("delta_aic_eff") is not None:
        return f"{row['combination']}  ΔAIC_eff = {row['delta_aic_eff']:.1f}"
    return f"{row['combination']}  ΔAIC = {row['delta_aic']:.1f}"


CV_COLUMNS = ("cv_rank", "combination", "cv_rmse_N", "folds", "failed_folds", "worst_fold",
              "message")


def _stops_summary(res) -> str:
    """``3 converged (2 by xtol, 1 by gtol), 1 budget; 2 start points could not be
    simulated``."""
    parts = []
    for stop in STOPS:
        n = res.start_stops.count(stop)
        if not n:
            continue
        text = f"{n} {stop}"
        if stop == "converged":  # SciPy's test of the last run, of the converged starts only
            conv = [c for c, x in zip(res.start_criteria, res.start_stops) if x == "converged"]
            crit = [f"{conv.count(c)} by {c}" for c in ("gtol", "ftol", "xtol", "ftol+xtol")
                    if c in conv]
            text += f" ({', '.join(crit)})" if crit else ""
        parts.append(text)
    out = ", ".join(parts)
    if res.n_rejected:
        out += f"; {res.n_rejected} start points could not be simulated"
    return out


def _f(v, fmt=".4g") -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "–"
    return format(v, fmt) if isinstance(v, float) else str(v)


def render_markdown(ranking, dataset, fig_names: dict[str, str], figure_format: str = "png",
                    overlay: Optional[str] = None, top: Sequence[str] = (), truth: bool = False,
                    notes: Sequence[str] = ()) -> str:
    """The text of ``report.md``: ``fig_names`` the figure file of each combination,
    ``overlay`` the overlay figure's file of the ``top`` combinations (``None``: not drawn),
    ``truth`` whether the figures show a synthetic dataset's truth, ``notes`` what could not
    be drawn."""
    from ..comparison import CRITERION_TEXT, OBJECTIVE
    from ..provenance import provenance

    prov = provenance(ranking.settings.to_dict())
    lines = [f"# musclebench comparison: {dataset.name}", ""]
    if getattr(dataset, "synthetic", False):
        provenance_text = str(getattr(getattr(dataset, "metadata", None), "provenance", "") or "")
        by = " (simulated by musclebench)" if "musclebench" in provenance_text.lower() else ""
        lines += [f"*The dataset is synthetic{by}.*", ""]
    lines += [
        f"- dataset sha256: `{ranking.dataset_hash}`",
        f"- trials: {len(dataset.trials)}, points: {dataset.n_points}",
        f"- musclebench {prov['musclebench']}, Python {prov['python']}, "
        + ", ".join(f"{k} {v}" for k, v in prov["dependencies"].items()),
        f"- plugins: {', '.join(prov['plugin_packages'])}",
        f"- settings: `{ranking.settings.to_dict()}`",
        f"- objective: {OBJECTIVE}",
    ]
    lines += [f"- note: {n}" for n in getattr(ranking, "notes", ())]
    lines += [
        "",
        "## Verdict",
        "",
    ]
    lines += [f"- {s}" for s in ranking.verdict().sentences()] or ["- no combination was fitted"]
    corrected = ranking.criterion == "aic_eff"
    lines += [
        "",
        f"## Ranking (by {'AIC_eff' if corrected else 'the naive AIC'})",
        "",
        f"Ranked by {CRITERION_TEXT[ranking.criterion]}. ΔAIC_eff and weight_eff count the "
        "likelihood for the effective number of independent residuals (docs/fitting.md); "
        "ΔAIC, weight and BIC are the naive criteria, every residual counted as independent. "
        "\"converged\" counts the starts at the best SSE that stopped on a convergence "
        "criterion, not on the evaluation budget.",
        "",
        "| rank | combination | status | k | RMSE [N] | ΔAIC_eff | weight_eff | AIC (naive) | "
        "ΔAIC (naive) | weight (naive) | BIC (naive) | starts at best | converged | "
        "at a bound |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in ranking.rows:
        lines.append(
            f"| {_f(r['rank'])} | {r['combination']} | {r['status']} | {_f(r['k'])} | "
            f"{_f(r['rmse_N'])} | {_f(r['delta_aic_eff'], '.1f')} | "
            f"{_f(r['weight_eff'], '.3g')} | {_f(r['aic'], '.1f')} | "
            f"{_f(r['delta_aic'], '.1f')} | {_f(r['akaike_weight'], '.3g')} | "
            f"{_f(r['bic'], '.1f')} | "
            f"{_f(r['starts_at_best'])} | {_f(r['converged_at_best'])} | "
            f"{_f(r['at_bound']) if r['at_bound'] else ''} |"
        )
    if ranking.cv is not None:
        lines += ["", "## Leave-one-length-out cross-validation", "",
                  "Each combination fitted without the trials at one MTC length, then "
                  "predicting them (only the held-out trials' switching times fitted); ranked "
                  "by the held-out RMSE.", "",
                  "| CV rank | combination | held-out RMSE [N] | worst held-out trial | "
                  "failed folds |", "|---|---|---|---|---|"]
        for r in ranking.cv.rows():
            lines.append(f"| {_f(r['cv_rank'])} | {r['combination']} | {_f(r['cv_rmse_N'])} | "
                         f"{_f(r['worst_fold'])} | {r['failed_folds']} |")
    if ranking.bootstrap is not None and not ranking.bootstrap.generating:
        lines += ["", "## Bootstrap of the verdict", "",
                  f"Not run: {ranking.bootstrap.failures[0]}. No role counts as decided."]
    elif ranking.bootstrap is not None:
        b = ranking.bootstrap
        lines += ["", "## Bootstrap of the verdict", "",
                  f"{b.n} replicates: the curves of {b.generating} plus its residuals, "
                  "resampled per trial in blocks that keep their autocorrelation; the leading "
                  f"combinations ({', '.join(b.combinations)}) refitted to each; the winner by "
                  f"corrected AIC. Failed replicates: {sum(w is None for w in b.winners)}.", "",
                  "| role | win frequency |", "|---|---|"]
        for role in ("combination", "activation", "eccentric", "series"):
            freq = b.frequencies(None if role == "combination" else role)
            lines.append(f"| {role} | " + ", ".join(f"{k} {v:.2f}" for k, v in freq.items())
                         + " |")
    if ranking.subsets is not None:
        lines += _subsets_section(ranking.subsets)
    failed = [r for r in ranking.rows if r["status"] != "ok"]
    if failed:
        lines += ["", "## Failed combinations", ""]
        lines += [f"- **{r['combination']}**: {r['message']}" for r in failed]
    if fig_names:
        lines += _figures_section(figure_format, overlay, top, truth, notes)
        lines += ["", f"![ranking](figures/ranking.{figure_format})", "",
                  "Waterfall: the final SSE of every start relative to the fit's best. A start "
                  "converged when a restart from its end point (a fresh trust region) lowered the "
                  f"SSE by less than {STATIONARY_RTOL:g} of it; `abandoned`: ended a run far above "
                  "the best start and was not refined further; `budget`: still improving when its restarts ran "
                  "out (not an optimum).", "",
                  f"![waterfall](figures/waterfall.{figure_format})", ""]
    lines += ["", "## Fitted parameters", "",
              "Standard errors: Wald, s² (JᵀJ)⁻¹ with s² = SSE/(N − k); \"std. error\" scaled by "
              "sqrt(N/N_eff) for the autocorrelated residuals, with the N_eff of the ranking's "
              "criteria (the same evidence), \"naive\" with every residual counted as "
              "independent (docs/fitting.md). At a bound: the fit's SSE still falls towards "
              "the bound there, so the value is the bound's, not an estimate with an error.", ""]
    for r in ranking.rows:
        res = ranking.results[r["combination"]]
        if not res.ok:
            continue
        lines += [f"### {res.combination}", ""]
        if res.combination in fig_names:
            lines += [f"![{res.combination}](figures/{fig_names[res.combination]})", ""]
        scaled = (f"std. error (N_eff = {res.stderr_n_eff:.4g})"
                  if math.isfinite(res.stderr_n_eff) else "std. error (naive: no N_eff)")
        lines += [f"| parameter | value | {scaled} | naive std. error |", "|---|---|---|---|"]
        for n in res.free:
            if n in res.at_bound:
                se = naive = f"at its {res.at_bound[n]} bound"
            else:
                se, naive = _f(res.stderr.get(n), '.3g'), _f(res.stderr_naive.get(n), '.3g')
            lines.append(f"| {n} | {_f(res.values[n], '.6g')} | {se} | {naive} |")
        if res.start_sse:
            lines += ["", f"Starts: {res.n_starts} ({_stops_summary(res)}); sorted final SSE: "
                      + ", ".join(_f(x, ".6g") for x in sorted(res.start_sse))]
        if res.correlated:
            lines += ["", "Poorly identifiable (|correlation| ≥ 0.95): " + "; ".join(
                f"{first} ~ {second} ({r:+.3f})" for first, second, r in res.correlated)]
        lines.append("")
    return "\n".join(lines) + "\n"


def _figures_section(fmt: str, overlay: Optional[str], top: Sequence[str], truth: bool,
                     notes: Sequence[str]) -> list[str]:
    """The report's section on the figures: what each shows, and the overlay figure."""
    from .curves import DENSE_POINTS, DENSE_STEP, ZOOM

    lines = ["", "## Figures", "",
             f"Figures are in `figures/` ({fmt}). Each combination's figure (below, under its "
             "fitted parameters) shows, one row per trial, the data (grey dots) and the fitted "
             f"model simulated on a dense grid (every {DENSE_STEP * 1e3:g} ms, at least "
             f"{DENSE_POINTS} points per trial, with the sample and switching times) by the "
             "same forward model and switching times as the fit, the residuals (model − data) "
             f"below, and zooms from {ZOOM[0] * 1e3:g} ms before to {ZOOM[1] * 1e3:g} ms after "
             "the trial's switching times of the fit, t_on (rise) and t_off (relaxation), where "
             "the sub-models differ; dotted lines mark those switching times (fitted per "
             "trial unless `--switching` is `shared` or `fixed`)."]
    if truth:
        lines[-1] += (" The dataset is synthetic: its truth (the generating combination at its "
                      "recorded parameters and per-trial switching times) is drawn dashed, "
                      "and the residual strip also shows model − truth.")
    if overlay:
        lines += ["", f"The top {len(top)} combinations ({', '.join(top)}) on the same data, "
                  "the legend with their ΔAIC_eff; zoom windows around the best fit's "
                  "switching times:", "", f"![top combinations](figures/{overlay})"]
    if notes:
        lines += [""] + [f"- {n}" for n in notes]
    return lines


def _subsets_section(result) -> list[str]:
    """The report's section on parameter-subset selection: the table and each path."""
    lines = ["", f"## Parameter subsets ({result.direction} selection)", "",
             f"Per combination, greedy {result.direction} selection of the fitted model "
             "parameters by AIC_eff (N_eff = "
             f"{result.n_eff:.1f}, the ranking's); a held parameter stays at its preset or "
             "dataset value. Candidates are tried in the order their sensitivities predict "
             "and each is fitted from the current optimum; ΔAIC_eff (full) compares the "
             "selected subset with the same combination's full fit (docs/analyses.md).", ""]
    lines += [f"- {s}" for s in result.sentences()]
    lines += ["", "| rank | combination | k | held at preset | path | ΔAIC_eff | weight_eff | "
              "ΔAIC_eff (full) | fits |", "|---|---|---|---|---|---|---|---|---|"]
    for r in result.rows():
        lines.append(f"| {_f(r['rank'])} | {r['combination']} | {_f(r['k'])} | "
                     f"{r['held'] or '–'} | {r['path'] or '–'} | "
                     f"{_f(r['delta_aic_eff'], '.1f')} | {_f(r['weight_eff'], '.3g')} | "
                     f"{_f(r['delta_full'], '+.2f')} | {r['fits']} |"
                     + (f" {r['message']}" if r["status"] != "ok" else ""))
    lines += ["", "Paths (each step: the candidates tried, predicted → fitted ΔAIC_eff; "
              "✓ taken):", ""]
    for name, sel in result.selections.items():
        if sel.status != "ok":
            lines.append(f"- **{name}**: {sel.message}")
            continue
        steps = []
        for st in sel.steps:
            tried = [f"{c.parameter} {_f(c.predicted, '+.1f')} → {_f(c.delta, '+.1f')}"
                     + (" ✓" if c.parameter == st.chosen else "")
                     for c in st.candidates if c.status != "skipped"]
            steps.append("; ".join(tried))
        lines.append(f"- **{name}**: " + " | ".join(steps))
    return lines
