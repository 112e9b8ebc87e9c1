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
