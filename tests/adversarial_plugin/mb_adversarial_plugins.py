"""Misbehaving eccentric branches for the adversarial corpus (tests/test_adversarial_*.py).

Each behaves like the Haeufle 2014 hyperbola in the main process and misbehaves only inside a
fit worker process (their laws call os/time functions, so they run uncompiled).

- ``sleepy``: sleeps forever (writes its pid to $MB_ADV_PIDDIR/<pid> first, if set);
- ``exiter``: ``os._exit(3)``;
- ``killer``: SIGKILLs itself;
- ``raiser``: raises RuntimeError("boom from raiser").
"""
import multiprocessing
import os
import signal
import time

from musclebench import hookimpl
from musclebench_plugins.eccentric.haeufle2014 import Haeufle2014


def _in_worker() -> bool:
    return multiprocessing.parent_process() is not None


def _misbehave(kind):  # pragma: no cover - runs in a worker
    if kind == "sleepy":
        d = os.environ.get("MB_ADV_PIDDIR")
        if d:
            open(os.path.join(d, str(os.getpid())), "w").close()
        while True:
            time.sleep(1000)
    if kind == "exiter":
        os._exit(3)
    if kind == "killer":
        os.kill(os.getpid(), signal.SIGKILL)
    raise RuntimeError("boom from raiser")


def _force(kind, v, q, fisom, a_rel, b_rel, ce, p):
    """The Haeufle 2014 eccentric hyperbola, except inside a fit worker. numba cannot compile
    the calls of _misbehave, so these laws run on the uncompiled path (with a warning)."""
    if _in_worker():
        _misbehave(kind)
    qf = q * fisom
    b_e = qf * (1.0 - p.F_e) / (qf + a_rel) * b_rel / p.S_e
    a_e = -p.F_e * qf
    return (qf + a_e) / (1.0 - v / (ce.l_opt * b_e)) - a_e


class _Bad(Haeufle2014):
    description = "adversarial test plugin"
    hyperbola = None  # use the force law (no closed form)


class Sleepy(_Bad):
    name = "sleepy"

    @staticmethod
    def force(v, q, fisom, a_rel, b_rel, ce, p):
        return _force("sleepy", v, q, fisom, a_rel, b_rel, ce, p)


class Exiter(_Bad):
    name = "exiter"

    @staticmethod
    def force(v, q, fisom, a_rel, b_rel, ce, p):
        return _force("exiter", v, q, fisom, a_rel, b_rel, ce, p)


class Killer(_Bad):
    name = "killer"

    @staticmethod
    def force(v, q, fisom, a_rel, b_rel, ce, p):
        return _force("killer", v, q, fisom, a_rel, b_rel, ce, p)


class Raiser(_Bad):
    name = "raiser"

    @staticmethod
    def force(v, q, fisom, a_rel, b_rel, ce, p):
        return _force("raiser", v, q, fisom, a_rel, b_rel, ce, p)


class Plugin:
    """For ``build_registry(extra_plugins=[Plugin()])``."""

    __name__ = "mb-adversarial-plugins"

    @hookimpl
    def register_submodels(self, register):
        for cls in (Sleepy, Exiter, Killer, Raiser):
            register(cls())


@hookimpl
def register_submodels(register):
    for cls in (Sleepy, Exiter, Killer, Raiser):
        register(cls())
