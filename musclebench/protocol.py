"""The stimulation protocol of an isometric contraction experiment (ICE).

A small module of its own, so that datasets can be read and validated without loading the
simulator (numba) or the plugins.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import ProtocolError

__all__ = ["Protocol"]


@dataclass(frozen=True)
class Protocol:
    """Stimulation protocol of an ICE: σ = 1 for t_on ≤ t < t_off, 0 otherwise, until t_end [s]."""

    t_on: float = 0.1
    t_off: float = 1.1
    t_end: float = 1.5

    def __post_init__(self) -> None:
        for name in ("t_on", "t_off", "t_end"):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ProtocolError(f"protocol {name} = {v!r} is not a finite number")
        if self.t_on < 0:
            raise ProtocolError(f"protocol t_on = {self.t_on} s is negative")
        if self.t_off < self.t_on:
            raise ProtocolError(
                f"protocol t_off = {self.t_off} s is before t_on = {self.t_on} s"
            )
        if self.t_end < self.t_off:
            raise ProtocolError(
                f"protocol t_end = {self.t_end} s is before t_off = {self.t_off} s"
            )

    def times(self, dt: float) -> np.ndarray:
        """Uniform sample times 0, dt, …, t_end."""
        if not (math.isfinite(dt) and dt > 0):
            raise ProtocolError(f"dt = {dt} must be a positive number of seconds")
        n = int(math.floor(self.t_end / dt + 1e-9)) + 1
        return np.arange(n) * dt
