"""A pointer kept for later must point into memory the caller owns.

numba frees a local array after the last statement that names it, whatever pointers into it
are still in use: ``scr = array_ptr(scratch)`` with ``scratch`` a local array made the template
read and write freed memory (rare, nondeterministic wrong ICEs). A pointer passed straight into a
call is safe for that call; one stored in a variable must come from a parameter of the function
(an array its caller keeps alive)."""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

import musclebench

KERNEL = Path(musclebench.__file__).resolve().parent / "kernel"


def _stored_pointers(tree: ast.AST):
    """(function, variable, array name) of every ``v = array_ptr(name)`` (also in tuples)."""
    for fn in ast.walk(tree):
        if not isinstance(fn, ast.FunctionDef):
            continue
        params = {a.arg for a in fn.args.args + fn.args.kwonlyargs}
        for node in ast.walk(fn):
            if not isinstance(node, ast.Assign):
                continue
            targets = node.targets[0].elts if isinstance(node.targets[0], ast.Tuple) else \
                node.targets
            values = node.value.elts if isinstance(node.value, ast.Tuple) else [node.value]
            for target, value in zip(targets, values):
                if (isinstance(value, ast.Call) and isinstance(value.func, ast.Name)
                        and value.func.id == "array_ptr" and value.args
                        and isinstance(value.args[0], ast.Name)):
                    yield fn.name, getattr(target, "id", "?"), value.args[0].id, params


@pytest.mark.parametrize("module", ["integrator.py", "template.py", "compose.py", "submodel.py"])
def test_stored_pointers_point_into_arrays_the_caller_owns(module):
    tree = ast.parse((KERNEL / module).read_text(encoding="utf-8"))
    found = list(_stored_pointers(tree))
    bad = [(f, v, a) for f, v, a, params in found if a not in params]
    assert not bad, f"{module}: pointers into local arrays kept in variables: {bad}"
    if module == "integrator.py":  # the check sees the integrator's stored pointers at all
        assert {("simulate", "scr", "scratch"), ("dp5_segment", "Wp", "W")} <= \
            {(f, v, a) for f, v, a, _ in found}


def test_the_check_finds_a_pointer_into_a_local_array():
    src = ("def f(T):\n"
           "    scratch = np.empty(4)\n"
           "    T, scr = array_ptr(T), array_ptr(scratch)\n"
           "    return g(T, scr)\n")
    found = [(f, v, a) for f, v, a, params in _stored_pointers(ast.parse(src))
             if a not in params]
    assert found == [("f", "scr", "scratch")]
