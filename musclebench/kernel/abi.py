"""The binary interface between the ICE template and the compiled laws of the sub-models.

Every law of a sub-model is compiled once, with its sub-model, into a C callback (a
``numba.cfunc``) of a fixed signature: floats by value, the parameter records and the
activation state by pointer, results written through an output pointer, and an ``int64``
status returned — :data:`~musclebench.kernel.status.OK`, or 0 when an exception escaped the
law (a C callback cannot propagate it: numba's wrapper reports it to ``sys.unraisablehook`` and
returns 0). A combination is then a table of addresses (:data:`SLOTS`) and a layout vector
(:data:`LAYOUT`): the template and the integrator, compiled once for all combinations, call the
laws through the table. Adding a sub-model compiles that sub-model only.

Pointers: ``ce`` → the core parameters (:data:`CE_FIELDS`, in order), ``p`` → the sub-model's
own parameters (its ``Parameters`` fields, in order), ``x`` → the activation state, ``o`` →
where the law writes its result(s).

Tangents (forward sensitivities): the *tangent wrapper* of a law (slot ``<law slot>_vt``)
computes the law's result, written through ``o`` as the primal wrapper does, and its
directional derivatives along ``nl`` directions at once ("lanes"). Its C signature is the
primal one followed by ``(W, ldw, nl, R)``: ``W`` is the tangent workspace (row r, lane c at
``W[r * ldw + c]``) and ``R`` lists the rows the wrapper reads and writes
(:data:`TANGENT_ROWS`): one row per scalar input, the first row of a state or a parameter
record (its entries in order), the first output row (outputs in consecutive rows), and the
first of the rows the law may use for its own intermediate values. The core laws have tangent
wrappers too (role ``core``, compiled like a sub-model); their primal versions are compiled
into the template.
"""
from __future__ import annotations

from numba import types as nt

from ..model.elements import CEParameters

_P = nt.CPointer(nt.float64)
_F = nt.float64
_I = nt.int64
_R = nt.CPointer(nt.int64)

#: The core parameter record, in the order of the parameter vector.
CE_FIELDS = tuple(CEParameters.model_fields)

#: law slot → (role, law name, C signature of its primal wrapper, outputs: a number, or
#: ``"state"`` for one per activation state)
LAW_ABI = {
    "act_initial_state": ("activation", "initial_state", _I(_P, _P), "state"),
    "act_derivative": ("activation", "derivative", _I(_P, _F, _F, _P, _P, _P), "state"),
    "act_activity": ("activation", "activity", _I(_P, _F, _P, _P, _P), 1),
    "ecc_force": ("eccentric", "force", _I(_F, _F, _F, _F, _F, _P, _P, _P), 1),
    "ecc_hyperbola": ("eccentric", "hyperbola", _I(_F, _F, _F, _F, _P, _P, _P), 2),
    "see_force": ("series", "see_force", _I(_F, _P, _P), 1),
    "see_slack_length": ("series", "slack_length", _I(_P, _P), 1),
    "ser_damping": ("series", "damping", _I(_P, _P, _P), 2),
    "ser_sde_force": ("series", "sde_force", _I(_F, _F, _P, _P, _P), 1),
    "core_f_isom": ("core", "f_isom", _I(_F, _P, _P), 1),
    "core_f_pee": ("core", "f_pee", _I(_F, _P, _P), 1),
    "core_hill_constants": ("core", "hill_constants", _I(_F, _F, _P, _P), 2),
}

#: law slot → the rows its tangent wrapper reads and writes, in the order of ``R``
#: (the law's arguments, then ``out`` and ``tmp``; ``see_slack_length`` has no tangent)
TANGENT_ROWS = {
    "act_initial_state": ("p", "out", "tmp"),
    "act_derivative": ("x", "sigma", "l_ce", "ce", "p", "out", "tmp"),
    "act_activity": ("x", "l_ce", "ce", "p", "out", "tmp"),
    "ecc_force": ("v", "q", "fisom", "a_rel", "b_rel", "ce", "p", "out", "tmp"),
    "ecc_hyperbola": ("q", "fisom", "a_rel", "b_rel", "ce", "p", "out", "tmp"),
    "see_force": ("l_see", "p", "out", "tmp"),
    "ser_damping": ("ce", "p", "out", "tmp"),
    "ser_sde_force": ("dv", "f_ce_pee", "ce", "p", "out", "tmp"),
    "core_f_isom": ("l_ce", "ce", "out", "tmp"),
    "core_f_pee": ("l_ce", "ce", "out", "tmp"),
    "core_hill_constants": ("l_ce", "q", "ce", "out", "tmp"),
}

#: tangent slot → C signature
TANGENT_ABI = {f"{slot}_vt": LAW_ABI[slot][2].return_type(*LAW_ABI[slot][2].args, _P, _I, _I,
                                                          _R)
               for slot in TANGENT_ROWS}

#: Slot of each wrapper in a combination's address table: the sub-models' laws, then every
#: tangent wrapper (the core's included).
SLOTS = {name: i for i, name in enumerate(
    [s for s, spec in LAW_ABI.items() if spec[0] != "core"] + list(TANGENT_ABI))}
N_SLOTS = len(SLOTS)

#: Entries of a combination's layout vector (int64).
LAYOUT = ("n_state", "off_activation", "off_eccentric", "off_series", "n_parameters",
          "has_hyperbola", "has_damping", "law_tmp_rows")
(L_NSTATE, L_OFF_A, L_OFF_E, L_OFF_S, L_NPAR, L_HAS_HYP, L_HAS_DAMP,
 L_LAW_TMP) = range(len(LAYOUT))
N_LAYOUT = len(LAYOUT)


def roles_with_core() -> tuple[str, ...]:
    """The groups whose laws are compiled as wrappers: the three roles and the core."""
    return ("activation", "eccentric", "series", "core")
