"""Misbehaving eccentric branches for the adversarial corpus (tests/test_adversarial_*.py).

Each behaves like the Haeufle 2014 hyperbola (on the plain-Python path, no kernel) in the main
process and misbehaves only inside a fit worker process: the main process still runs plugin
code once for the cost estimate of comparison._cost_estimate (which is being replaced), and
that must not be what the tests exercise.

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


class _Bad(Haeufle2014):
    kernel = None
    description = "adversarial test plugin"

    def misbehave(self):  # pragma: no cover - runs in a worker
        raise NotImplementedError

    def hyperbola(self, q, fisom, a_rel, b_rel, p):
        if _in_worker():
            self.misbehave()
        return super().hyperbola(q, fisom, a_rel, b_rel, p)

    def force(self, v, q, fisom, a_rel, b_rel, ce, p):
        if _in_worker():
            self.misbehave()
        return super().force(v, q, fisom, a_rel, b_rel, ce, p)


class Sleepy(_Bad):
    name = "sleepy"

    def misbehave(self):
        d = os.environ.get("MB_ADV_PIDDIR")
        if d:
            open(os.path.join(d, str(os.getpid())), "w").close()
        while True:
            time.sleep(1000)


class Exiter(_Bad):
    name = "exiter"

    def misbehave(self):
        os._exit(3)


class Killer(_Bad):
    name = "killer"

    def misbehave(self):
        os.kill(os.getpid(), signal.SIGKILL)


class Raiser(_Bad):
    name = "raiser"

    def misbehave(self):
        raise RuntimeError("boom from raiser")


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
