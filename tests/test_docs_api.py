"""The API reference (docs/api.md) lists every public name, at the module that defines it.

The Sphinx build (CI, ``-W``) fails on a reference of the page that does not resolve; this fast
check says which table row is missing or stale without building the site.
"""
from __future__ import annotations

import re
from pathlib import Path

import musclebench as mb

API = Path(__file__).resolve().parents[1] / "docs" / "api.md"


def _home(name: str) -> str:
    if name == "hookimpl":          # a pluggy marker instance, documented in hookspecs
        return "musclebench.hookspecs.hookimpl"
    obj = getattr(mb, name)
    return f"{obj.__module__}.{obj.__qualname__}"


def test_every_public_name_in_the_api_reference():
    text = API.read_text(encoding="utf-8")
    rows = dict(re.findall(r"^\| `mb\.(\w+)` \| (.*?) \|$", text, re.M))
    missing = [n for n in mb.__all__ if n not in rows]
    assert not missing, f"docs/api.md: no row `mb.NAME` for {missing}"
    documented = set(re.findall(r"\.\. automodule:: ([\w.]+)", text))
    for name in mb.__all__:
        if name == "__version__":
            continue
        home = _home(name)
        target = re.search(r"\{py:\w+\}`([\w.]+)`", rows[name])
        assert target and target.group(1) == home, (
            f"docs/api.md: mb.{name} is {home}, the table says {rows[name]}")
        module = home.rsplit(".", 1)[0]
        assert module in documented, f"docs/api.md: no automodule of {module} (home of mb.{name})"
