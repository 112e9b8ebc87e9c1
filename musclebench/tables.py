"""Tables for notebooks: pandas DataFrames and HTML of result rows.

The rows are the plain dicts the results already hold (:attr:`musclebench.comparison.Ranking.rows`
and the like); this module only presents them. pandas is optional (``pip install
'musclebench[notebook]'``).
"""
from __future__ import annotations

import html
import math
from typing import Any, Mapping, Optional, Sequence

from .errors import MusclebenchError


def to_dataframe(rows: Sequence[Mapping[str, Any]], columns: Sequence[str], index: Optional[str] = None):
    """A :class:`pandas.DataFrame` of ``rows`` with ``columns`` in that order (missing values
    as NaN/None), indexed by ``index`` if given."""
    try:
        import pandas as pd
    except ImportError:
        raise MusclebenchError("to_dataframe() needs pandas, which is not installed: "
                               "pip install 'musclebench[notebook]' (or pandas)") from None
    frame = pd.DataFrame([{c: r.get(c) for c in columns} for r in rows], columns=list(columns))
    return frame.set_index(index) if index else frame


def _cell(v: Any, floatfmt: str) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "–"
    if isinstance(v, float):
        return format(v, floatfmt)
    return html.escape(str(v))


def html_table(rows: Sequence[Mapping[str, Any]], columns: Sequence[str],
               caption: str = "", floatfmt: str = ".5g",
               notes: Sequence[str] = ()) -> str:
    """An HTML table of ``rows`` (every value escaped), with a caption and note lines above."""
    head = "".join(f"<th>{html.escape(c)}</th>" for c in columns)
    body = "".join("<tr>" + "".join(f"<td>{_cell(r.get(c), floatfmt)}</td>" for c in columns)
                   + "</tr>" for r in rows)
    cap = f"<caption>{html.escape(caption)}</caption>" if caption else ""
    lines = "".join(f"<p>{html.escape(n)}</p>" for n in notes)
    return f"<div>{lines}<table>{cap}<thead><tr>{head}</tr></thead><tbody>{body}</tbody></table></div>"
