"""Every hook in musclebench/hookspecs.py is documented in docs/plugins.md (as in datasette)."""
from __future__ import annotations

import inspect
import re

import pytest

from musclebench import hookspecs

from conftest import ROOT

DOC = ROOT / "docs" / "plugins.md"


def hook_names() -> list[str]:
    return sorted(
        name for name, fn in inspect.getmembers(hookspecs, inspect.isfunction)
        if hasattr(fn, f"{hookspecs.PROJECT}_spec")
    )


def test_there_are_hooks():
    assert {"register_submodels", "register_presets"} <= set(hook_names())


@pytest.mark.parametrize("hook", hook_names())
def test_hook_is_documented(hook):
    text = DOC.read_text(encoding="utf-8")
    headings = [line for line in text.splitlines() if line.startswith("#")]
    assert any(re.search(rf"\b{re.escape(hook)}\b", h) for h in headings), \
        f"hook {hook!r} has no heading in {DOC.relative_to(ROOT)}"
    sig = str(inspect.signature(getattr(hookspecs, hook)))
    args = re.findall(r"(\w+)\s*:", sig)
    for arg in args:
        assert arg in text, f"argument {arg!r} of hook {hook!r} is not documented"
