"""Exception types.

Every error a user can cause derives from :class:`MusclebenchError`; the CLI prints its message
and exits non-zero without a traceback. Anything else escaping is a bug in musclebench.
"""
from __future__ import annotations


class MusclebenchError(Exception):
    """Base class of every user-facing error (bad input, broken plugin, solver failure)."""

    exit_code = 2


class ParameterError(MusclebenchError, ValueError):
    """A parameter is unknown, mistyped or outside its bounds."""


class ProtocolError(MusclebenchError, ValueError):
    """An impossible stimulation protocol or sample-time vector."""


class PluginError(MusclebenchError):
    """A plugin failed to load or registered something invalid, or a name is unknown."""


class DatasetError(MusclebenchError):
    """A dataset failed validation.

    Parameters
    ----------
    problems
        Every problem found, each already naming its file, line or field.
    """

    def __init__(self, problems: list[str] | str, path: object | None = None):
        if isinstance(problems, str):
            problems = [problems]
        self.problems = list(problems)
        self.path = path
        head = f"dataset {path}: " if path is not None else ""
        if len(self.problems) == 1:
            msg = head + self.problems[0]
        else:
            msg = head + f"{len(self.problems)} problems\n" + "\n".join(
                f"  - {p}" for p in self.problems
            )
        super().__init__(msg)


class SimulationError(MusclebenchError):
    """The simulator could not produce a trajectory (integrator failure).

    ``infeasible`` is True when the parameter values have no computable trajectory (no force
    equilibrium, an ill-posed state, the step budget or step-size underflow), False when a law
    returned an invalid value or raised: a fit replaces infeasible start points by others.
    """

    infeasible: bool = False


class LawRaisedError(SimulationError):
    """Sub-model law code raised an exception (compiled or not): a bug of the plugin, not an
    infeasible parameter value. A fit that meets one fails with its message (it is neither a
    penalty nor a zero derivative), and so does its combination in a comparison."""

    infeasible = False


class IllPosedStateError(SimulationError):
    """No finite CE velocity balances the forces (docs/model.md §5, undamped case).

    Attributes
    ----------
    time, l_ce, q, state
        Where it happened.
    """

    infeasible = True

    def __init__(self, message: str, time: float, l_ce: float, q: float):
        super().__init__(message)
        self.time = time
        self.l_ce = l_ce
        self.q = q


class FitError(MusclebenchError):
    """A fit could not be set up or did not run."""


class DatasetWarning(UserWarning):
    """Implausible but possible data (a dead channel, a spike, forces near F_max)."""
