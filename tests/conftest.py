"""Shared fixtures of the musclebench test suite."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path
from typing import Sequence

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: MTC lengths [m] of the eight piglet ICEs (Kleinbach et al. 2017), in MODEL order.
PIGLET_LENGTHS = (0.0523, 0.0541, 0.0560, 0.0578, 0.0615, 0.0633, 0.0664, 0.0677)
#: Kleinbach file tags h085..h110, in the same order as PIGLET_LENGTHS.
PIGLET_TAGS = ("085", "088", "091", "094", "100", "103", "108", "110")


@pytest.fixture(scope="session")
def shared_dir() -> Path:
    """``../shared`` next to the repository (reference data); skip if absent."""
    path = ROOT.parent / "shared"
    if not path.is_dir():
        pytest.skip(f"reference data directory {path} not available")
    return path


@pytest.fixture(scope="session")
def kleinbach_dir(shared_dir: Path) -> Path:
    """LS-DYNA piglet ICE simulations of Kleinbach et al. (2017); skip if absent."""
    path = shared_dir / "research-data" / "kleinbach2017-ehtmm-simulations" / "piglet" / \
        "activationdynamics"
    if not path.is_dir():
        pytest.skip(f"{path} not available")
    return path


@pytest.fixture(scope="session")
def registry():
    """The registry of the installed plugins."""
    from musclebench.registry import get_registry

    return get_registry()


@pytest.fixture(scope="session")
def piglet_lengths() -> tuple[float, ...]:
    return PIGLET_LENGTHS


def make(activation: str, eccentric: str, series: str, preset: str = "piglet", **values):
    """(combination, parameters) with ``values`` given as ``group__name=value``."""
    import musclebench as mb

    comb = mb.combination(activation, eccentric, series)
    qual = {k.replace("__", "."): v for k, v in values.items()}
    return comb, comb.parameters(preset, qual)


def run_cli(args: Sequence[str], env_extra: dict | None = None, timeout: float = 120,
            cwd: Path | None = None) -> subprocess.CompletedProcess:
    """Run ``python -m musclebench ARGS`` in a subprocess (text output)."""
    env = dict(os.environ)
    env.update(env_extra or {})
    return subprocess.run([sys.executable, "-m", "musclebench", *args], capture_output=True,
                          text=True, timeout=timeout, env=env, cwd=cwd or ROOT)


def python_forces(comb, p, l, v, q, l_mtc):
    """(F_CE, F_PEE, F_SEE, F_SDE) at (ℓ_CE, v, q) from the laws called directly in Python:
    the core's concentric hyperbola, the eccentric plugin's force (or its hyperbola), the series
    plugin's SEE and its SDE (or its linear damping) — no kernel involved."""
    from musclebench.kernel.laws import laws_of
    from musclebench.model.elements import f_pee

    fce = ce_force(v, l, q, comb, p)
    ser = laws_of(comb.series)
    fpee = f_pee(l, p.ce)
    fsee = ser["see_force"](l_mtc - l, p.series)
    if ser["damping"] is not None:
        dmax, r_se = ser["damping"](p.ce, p.series)
        fsde = dmax * ((1 - r_se) * (fce + fpee) / p.ce.F_max + r_se) * (-v)
    else:
        fsde = ser["sde_force"](-v, fce + fpee, p.ce, p.series)
    return fce, fpee, fsee, fsde


def ce_force(v, l, q, comb, p):
    """F_CE [N] from the laws in Python: concentric core hyperbola or the eccentric plugin."""
    from musclebench.kernel.laws import laws_of
    from musclebench.model.elements import f_isom, hill_constants

    ecc = laws_of(comb.eccentric)
    fi = f_isom(l, p.ce)
    a_rel, b_rel = hill_constants(l, q, p.ce)
    if v <= 0:
        return p.ce.F_max * ((q * fi + a_rel) / (1 - v / (p.ce.l_opt * b_rel)) - a_rel)
    if ecc["hyperbola"] is not None:
        ae, be = ecc["hyperbola"](q, fi, a_rel, b_rel, p.ce, p.eccentric)
        return p.ce.F_max * ((q * fi + ae) / (1 - v / (p.ce.l_opt * be)) - ae)
    return p.ce.F_max * ecc["force"](v, q, fi, a_rel, b_rel, p.ce, p.eccentric)


def compiled_law(func):
    """``func`` compiled by numba exactly as the kernel compiler compiles a law (helpers
    included), for checking the compiled laws directly."""
    import numba

    from musclebench.kernel.laws import jittable

    return jittable(func, numba.njit, {})


def as_tuple(params):
    """A parameter model as the named tuple the compiled laws read."""
    from collections import namedtuple

    fields = list(type(params).model_fields)
    return namedtuple(type(params).__name__, fields)(*[float(getattr(params, f)) for f in fields])
