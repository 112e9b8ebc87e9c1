"""Sphinx configuration of the musclebench documentation site.

Build (warnings are errors, as in CI)::

    python3 -m pip install -e '.[docs]'
    python3 -m sphinx -W --keep-going -b html docs /tmp/docs-html

The guides are the Markdown files of this directory, read as they are by myst-parser; the API
reference (api.md) is generated from the numpy-style docstrings by autodoc and napoleon.
"""
from __future__ import annotations

import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # the checkout's musclebench, also when it is not installed
os.environ.setdefault("MPLBACKEND", "Agg")

import musclebench  # noqa: E402

project = "musclebench"
author = "musclebench developers"
copyright = "musclebench developers"
release = version = musclebench.__version__

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",
    "sphinx.ext.viewcode",
]

source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
root_doc = "index"
exclude_patterns = ["_build", "**/.ipynb_checkpoints"]

# Markdown: GitHub-style anchors so that the guides' links ``fitting.md#failures`` resolve.
myst_heading_anchors = 4
myst_enable_extensions = ["colon_fence"]

# autodoc + napoleon (numpy-style docstrings)
napoleon_google_docstring = False
napoleon_numpy_docstring = True
napoleon_use_rtype = False
# Attributes sections as :ivar: fields: an attribute that autodoc also documents as a member
# (e.g. SubModel.Parameters) is then not described twice.
napoleon_use_ivar = True
autodoc_member_order = "bysource"
autodoc_typehints = "signature"
autodoc_default_options = {"members": True}

html_theme = "alabaster"
html_title = f"musclebench {release}"
html_static_path: list[str] = []

# Cross-references.
#
# 1. Re-exported names: ``musclebench.param`` or ``musclebench.data.load_dataset`` in a docstring
#    or page resolve to the object's documented home (``musclebench.parameters.param``,
#    ``musclebench.data.dataset.load_dataset``).
# 2. The docstrings also name internal objects and third-party types, so the site is not built
#    in nitpicky mode; but an unresolved reference to a musclebench object in a page written
#    for the site (Markdown: the API table, the index, the tutorials, the guides) fails the
#    build (with -W) instead of silently rendering as plain text.


def _canonical(target: str):
    import importlib

    parts = target.split(".")
    for i in range(len(parts) - 1, 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:i]))
        except ImportError:
            continue
        try:
            for attr in parts[i:]:
                obj = getattr(obj, attr)
        except AttributeError:
            return None
        mod, qual = getattr(obj, "__module__", None), getattr(obj, "__qualname__", None)
        if mod and qual and f"{mod}.{qual}" != target:
            return f"{mod}.{qual}"
        return None
    return None


def _missing_reference(app, env, node, contnode):
    if node.get("refdomain") != "py":
        return None
    target = node.get("reftarget", "")
    if not target.startswith("musclebench"):
        return None
    canonical = _canonical(target)
    if canonical:
        domain = env.get_domain("py")
        node = node.deepcopy()
        node["reftarget"] = canonical
        resolved = domain.resolve_xref(env, node["refdoc"], app.builder, node["reftype"],
                                       canonical, node, contnode)
        if resolved is not None:
            return resolved
    if str(node.source or "").endswith(".md"):
        from sphinx.util import logging

        logging.getLogger(__name__).warning(
            "unresolved reference to %s", target, location=node, type="musclebench",
            subtype="xref")
    return None


def setup(app):
    app.connect("missing-reference", _missing_reference)
