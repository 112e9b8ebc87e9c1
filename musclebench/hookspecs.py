"""Every hook a musclebench plugin can implement.

A plugin is a module (or object) registered under the entry-point group ``musclebench.plugins``.
The built-in sub-models in ``musclebench_plugins`` (``plugins/musclebench_plugins/``) are
registered exactly this way.

Example
-------
.. code-block:: python

    from musclebench import hookimpl

    @hookimpl
    def register_submodels(register):
        register(MyActivation())
"""
from __future__ import annotations

from typing import Callable

import pluggy

PROJECT = "musclebench"
hookspec = pluggy.HookspecMarker(PROJECT)
hookimpl = pluggy.HookimplMarker(PROJECT)


@hookspec
def register_submodels(register: Callable[[object], None]) -> None:
    """Register sub-models by calling ``register(submodel)`` once for each.

    ``submodel`` is an instance of :class:`musclebench.model.roles.ActivationModel`,
    :class:`~musclebench.model.roles.EccentricBranch` or
    :class:`~musclebench.model.roles.SeriesElement` whose laws are static methods (see
    docs/plugins.md). Its ``role`` and ``name`` together must be unique; the built-ins register
    first, so a third-party duplicate of a built-in name is the one skipped and reported.
    """


@hookspec
def register_presets(register: Callable[[object], None]) -> None:
    """Register named parameter presets by calling ``register(preset)`` with a
    :class:`musclebench.presets.Preset`."""
