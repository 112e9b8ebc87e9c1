"""Result files of a profile-likelihood analysis: ``profile.json`` (everything),
``profile.csv`` (every grid point), ``intervals.csv`` (one row per parameter),
``figures/<parameter>.png`` (deviance against value, threshold and interval) and ``report.md``.
"""
from __future__ import annotations

import math
from pathlib import Path

from ..profile_likelihood import ParameterProfile, ProfileResult
from .figures import COLOURS, COLUMN_WIDTH, LINES, SERIES, pyplot, save
from ..files import atomic_write, format_csv, safe_filename, write_json
from ..provenance import provenance

POINT_COLUMNS = ("parameter", "value", "sse", "deviance", "status", "message")
INTERVAL_COLUMNS = ("parameter", "estimate", "stderr", "stderr_naive", "lower_95", "upper_95",
                    "kind",
                    "lower_end", "upper_end", "bounds", "points", "failed_points",
                    "lower_sse_found", "message")


def profile_figure(prof: ParameterProfile, combination: str):
    """Deviance D(θ) of one parameter, the χ²₁ 95 % threshold and the interval."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(COLUMN_WIDTH, 2.5))
    ok = sorted((p for p in prof.points if p.status == "ok"), key=lambda p: p.value)
    ax.plot([p.value for p in ok], [p.deviance for p in ok], "o-", ms=3, color=SERIES[0])
    failed = [p.value for p in prof.points if p.status != "ok"]
    if failed:
        ax.plot(failed, [prof.threshold] * len(failed), "x", color=SERIES[1], label="fit failed")
    ax.axhline(prof.threshold, color=COLOURS["zero"], lw=LINES["guide"], ls="--",
               label=f"bound {prof.threshold:.3g}")
    ax.axvline(prof.estimate, color=COLOURS["switch"], lw=LINES["guide"])
    lo, hi = prof.interval
    for end in (lo, hi):
        if end is not None:
            ax.axvline(end, color=SERIES[2], lw=LINES["guide"])
    for b in (prof.lower_bound, prof.upper_bound):
        if math.isfinite(b) and ok and ok[0].value <= b <= ok[-1].value:
            ax.axvline(b, color=SERIES[1], lw=LINES["guide"], ls=":")
    ax.set_xlabel(prof.parameter)
    ax.set_ylabel("N_eff ln(SSE/SSE_min)")
    ax.set_title(f"{combination}: {prof.parameter} ({prof.kind})")
    ax.legend()
    fig.tight_layout()
    return fig


def write_profile_outputs(result: ProfileResult, output, settings: dict) -> Path:
    """Write every result file of ``result`` to ``output``; returns the report path."""
    out = Path(output)
    write_json(out / "profile.json", dict(result.to_dict(), provenance=provenance(settings)))
    rows = [r for p in result.profiles.values() for r in p.rows()]  # every grid point
    atomic_write(out / "profile.csv", format_csv(rows, POINT_COLUMNS))
    atomic_write(out / "intervals.csv", format_csv(result.interval_rows(), INTERVAL_COLUMNS))
    names = {}
    for name, prof in result.profiles.items():
        if prof.status != "ok":
            continue
        path = out / "figures" / f"{safe_filename(name)}.png"
        save(profile_figure(prof, result.combination), path)
        names[name] = path.name
    report = out / "report.md"
    atomic_write(report, render_markdown(result, names))
    return report


def _f(v, fmt=".4g") -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "–"
    return format(v, fmt) if isinstance(v, float) else str(v)


def render_markdown(result: ProfileResult, fig_names: dict[str, str]) -> str:
    fit = result.fit
    bound = result.bound
    lines = [f"# Profile likelihoods: {result.combination} on {result.dataset_name}", "",
             f"Fit: SSE {fit.sse:.6g} N², N = {fit.n_points}, N_eff = {_f(fit.n_eff, '.1f')}; "
             f"deviance D = N_eff ln(SSE/SSE_min), interval where D < {bound:.4g} "
             f"({result.level_text}). identifiable: D crosses the bound on both sides; "
             "one-sided: on one; flat: on neither within the bounds. The standard error is "
             "the Wald one on the same likelihood (× sqrt(N/N_eff); the naive one counts "
             "every residual as independent).", "",
             "| parameter | estimate | std. error | naive std. error | 95 % interval | class | "
             "walk ended (low, high) |",
             "|---|---|---|---|---|---|---|"]
    for r in result.interval_rows():
        lines.append(f"| {r['parameter']} | {_f(r['estimate'], '.5g')} | "
                     f"{_f(r['stderr'], '.3g')} | {_f(r['stderr_naive'], '.3g')} | "
                     f"[{_f(r['lower_95'], '.5g')}, {_f(r['upper_95'], '.5g')}] | {r['kind']} | "
                     f"{r['lower_end']}, {r['upper_end']} |")
    lower = [n for n, p in result.profiles.items() if p.lower_sse_found]
    if lower:
        lines += ["", "The profiles of " + ", ".join(lower) + " found a lower SSE than the fit: "
                  "the fit was not at the global optimum (deviances are measured from the "
                  "lowest SSE found)."]
    for name, fname in fig_names.items():
        lines += ["", f"![{name}](figures/{fname})"]
    return "\n".join(lines) + "\n"
