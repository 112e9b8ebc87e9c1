"""Dependencies point downward only: a module imports from its own layer or the ones below,
never from a layer above (function-level imports included). The layers, from the bottom:

    errors, files (I/O), executors, resumable, progress, tables, parameters, protocol
    model                    (elements, roles, combination)
    kernel, simulate         (the compiled ICE simulator)
    registry, hookspecs, presets, provenance   (plugins)
    data, forward            (datasets; the forward model of a fit)
    fit
    comparison and the analyses built on it (crossval, bootstrap, verdict, profile, recovery,
    subsets)
    analyses, report
    cli

docs/architecture.md shows the same picture and where each job lives.
"""
import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "musclebench"

LAYERS = [
    ("errors", "files", "executors", "resumable", "progress", "tables", "parameters",
     "protocol", "_version"),
    ("model",),
    ("kernel", "simulate"),
    ("registry", "hookspecs", "presets", "provenance"),
    ("data", "forward"),
    ("fit",),
    ("comparison", "_compare_checks", "crossval", "bootstrap", "verdict",
     "profile_likelihood", "recovery", "subsets"),
    ("analyses", "report"),
    ("cli", "__main__"),
]


def layer_of(module: str):
    """The layer of a module path below musclebench (``fit.problem`` → 5); None if unknown."""
    best = None
    for i, names in enumerate(LAYERS):
        for n in names:
            if (module == n or module.startswith(n + ".")) and (best is None or len(n) > best[1]):
                best = (i, len(n))
    return None if best is None else best[0]


def modules():
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE).with_suffix("")
        parts = list(rel.parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        if parts:  # musclebench/__init__.py: the lazy public names of every layer
            yield ".".join(parts), path


#: Names defined in musclebench/__init__.py itself (no dependencies); any other name imported
#: from the package root is a lazy facade attribute and hides where it comes from.
ROOT_NAMES = ("__version__", "hookimpl", "hookspec")


def imports(name: str, path: Path, source: str = None):
    """(imported module below musclebench, line) for every import of the package in a file
    (``"<facade>.X"`` for a name taken from the package root's lazy attributes)."""
    package = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
    tree = ast.parse(source if source is not None else path.read_text(encoding="utf-8"))
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            elif node.module and node.module.split(".")[0] == "musclebench":
                mod = node.module.partition(".")[2]
            else:
                continue
            for alias in node.names:
                target = f"{mod}.{alias.name}" if mod else alias.name
                if not mod and layer_of(target) is None:
                    if alias.name not in ROOT_NAMES:
                        yield f"<facade>.{alias.name}", node.lineno
                    continue
                yield (target if layer_of(target) is not None else mod), node.lineno
        elif isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.startswith("musclebench."):
                    yield alias.name.partition(".")[2], node.lineno


def test_every_module_has_a_layer():
    unknown = [name for name, _ in modules() if layer_of(name) is None]
    assert not unknown, f"add these modules to LAYERS: {unknown}"


def test_no_module_imports_from_a_layer_above():
    upward = []
    for name, path in modules():
        mine = layer_of(name)
        for target, line in imports(name, path):
            where = f"{path.relative_to(PACKAGE.parent)}:{line}: {name}"
            if target.startswith("<facade>."):
                upward.append(f"{where} imports {target[9:]} from the package root; import it "
                              "from the module that defines it")
                continue
            theirs = layer_of(target)
            if theirs is not None and theirs > mine:
                upward.append(f"{where} (layer {mine}) imports {target} (layer {theirs})")
    assert not upward, "upward imports:\n" + "\n".join(upward)


@pytest.mark.parametrize("module, filename, source, expected", [
    ("data.mod", "mod.py", "from ..comparison import compare", ["comparison.compare"]),
    ("data.sub.mod", "mod.py", "from ...fit.problem import FitProblem",
     ["fit.problem.FitProblem"]),
    ("data", "__init__.py", "from .schema import TOML_NAME", ["data.schema.TOML_NAME"]),
    ("data.mod", "mod.py", "from .. import combination", ["<facade>.combination"]),
    ("data.mod", "mod.py", "from .. import __version__", []),
    ("data.mod", "mod.py", "import musclebench.cli", ["cli"]),
])
def test_the_import_reader_resolves_what_it_checks(module, filename, source, expected):
    """The check reads what it checks: relative imports resolve to package paths, names from
    the root are flagged, so an upward import cannot hide."""
    got = [t for t, _ in imports(module, Path(filename), source)]
    assert got == expected
    if expected and not expected[0].startswith("<"):
        assert layer_of(expected[0]) is not None
