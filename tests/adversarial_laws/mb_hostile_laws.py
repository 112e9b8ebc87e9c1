"""Hostile sub-model laws for the adversarial corpus (tests/test_adversarial_laws.py).

``hostile`` is Zajac's activation whose law misbehaves, chosen by the parameter
``activation.mode``, once the activity q exceeds ``activation.above``, or for ``mode`` 7 and 8 once
``activation.tau`` exceeds ``activation.above`` (a parameter value away from the start point):

====  ===========================================================================
mode  misbehaviour
====  ===========================================================================
0     none: exactly Zajac's law
1     divides by σ: ZeroDivisionError after t_off (q is still above the threshold)
2     raises RuntimeError("hostile law: q above its threshold")
3     raises MemoryError("hostile law: out of memory")
4     returns NaN
5     prints a line (every call) and otherwise behaves
6     prints "hostile law loops" and loops forever
7     raises RuntimeError("hostile law: tau above its threshold")
8     returns NaN once tau is above the threshold
====  ===========================================================================

One law for every mode, so its kernel is compiled once for all the tests. ``quitter`` does
what numba cannot compile (so it runs on the uncompiled path): ``mode`` 1 calls sys.exit(3),
2 raises KeyboardInterrupt, 3 sleeps forever, 4 writes a line to file descriptor 1 at every
call (and otherwise behaves).
"""
import math
import os
import sys
import time

from musclebench import hookimpl, param
from musclebench_plugins.activation.zajac import Zajac, ZajacParameters


class HostileParameters(ZajacParameters):
    mode: float = param(0.0, 0.0, 10.0, "1", "which misbehaviour (see the module docstring)")
    above: float = param(0.5, 0.0, 2.0, "1", "threshold of q (or of tau) beyond which it begins")


class Hostile(Zajac):
    name = "hostile"
    Parameters = HostileParameters
    fitted_by_default = ("tau",)
    description = "adversarial test plugin"

    @staticmethod
    def derivative(x, sigma, l_ce, ce, p):
        dq = x[0] - p.q0
        rate = (sigma - sigma * (1.0 - p.beta) * dq - p.beta * dq) / p.tau
        high = x[0] > p.above
        if p.mode == 1.0 and high and sigma == 0.0:
            rate = rate / sigma
        elif p.mode == 2.0 and high:
            raise RuntimeError("hostile law: q above its threshold")
        elif p.mode == 3.0 and high:
            raise MemoryError("hostile law: out of memory")
        elif p.mode == 4.0 and high:
            rate = rate * math.nan
        elif p.mode == 5.0:
            print("hostile law prints")
        elif p.mode == 6.0 and high:
            print("hostile law loops")
            k = 0
            while k >= 0:
                k = (k + 1) % 1000
        elif p.mode == 7.0 and p.tau > p.above:
            raise RuntimeError("hostile law: tau above its threshold")
        elif p.mode == 8.0 and p.tau > p.above:
            rate = rate * math.nan
        return (rate,)


class Quitter(Hostile):
    name = "quitter"

    @staticmethod
    def derivative(x, sigma, l_ce, ce, p):
        if p.mode == 4.0:
            os.write(1, b"quitter writes to fd 1\n")
        if x[0] > p.above:
            if p.mode == 1.0:
                sys.exit(3)
            if p.mode == 2.0:
                raise KeyboardInterrupt
            if p.mode == 3.0:
                print("quitter law sleeps", flush=True)
                while True:
                    time.sleep(0.05)
        dq = x[0] - p.q0
        return ((sigma - sigma * (1.0 - p.beta) * dq - p.beta * dq) / p.tau,)


class Plugin:
    """For ``build_registry(extra_plugins=[Plugin()])``."""

    __name__ = "mb-hostile-laws"

    @hookimpl
    def register_submodels(self, register):
        register(Hostile())
        register(Quitter())


@hookimpl
def register_submodels(register):
    register(Hostile())
    register(Quitter())
