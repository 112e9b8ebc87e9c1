"""Synthetic ICE datasets simulated by musclebench itself (with known truth).

The embedded default ``datasets/piglet`` is :func:`piglet_synthetic` with seed 2016; regenerate
it with ``musclebench datasets generate-piglet datasets/piglet``. Generation is deterministic:
the same seed, musclebench version and platform give the same bytes.

Random draws, in this order, from ``numpy.random.default_rng(seed)``: the t_on offsets of all
trials (uniform in ``on_delay``), then the t_off offsets (uniform in ``off_delay``), both rounded
to 0.1 ms; then, trial by trial, Gaussian noise of sd ``noise_sd`` for every sample. Forces are
rounded to 1e-9 N (far below the noise) so that last-bit differences of the floating-point
library between machines do not change the files.
"""
from __future__ import annotations

from typing import Any, Mapping, Optional

import numpy as np

from .. import __version__
from .dataset import Dataset, Trial
from .literature import (
    GUENTHER2007_CITATION, PIGLET_PROTOCOL, PIGLET_SIM_LENGTHS, PIGLET_SUFFIXES,
    REFERENCE_COMBINATION, fixed_parameters,
)
from .schema import DatasetMetadata

PIGLET_SEED = 2016
PIGLET_COMBINATION = "/".join(REFERENCE_COMBINATION)
#: Integrator tolerance used for generation, pinned so that a change of the simulator's default
#: does not silently change generated data.
GENERATION_RTOL = 2e-8


def synthetic_dataset(
    combination: str,
    lengths: Mapping[str, float],
    metadata: Mapping[str, Any],
    *,
    preset: Optional[str] = None,
    values: Optional[Mapping[str, float]] = None,
    protocol: Mapping[str, float] = PIGLET_PROTOCOL,
    dt: float = 1e-3,
    noise_sd: float = 0.05,
    on_delay: tuple[float, float] = (0.003, 0.008),
    off_delay: tuple[float, float] = (0.002, 0.010),
    seed: int = PIGLET_SEED,
    rtol: float = GENERATION_RTOL,
    trial_protocols: Optional[Mapping[str, Mapping[str, float]]] = None,
) -> Dataset:
    """Simulate ICEs with known parameters and per-trial switching delays, add noise.

    Parameters
    ----------
    combination
        ``"activation/eccentric/series"``.
    lengths
        Trial id → MTC length [m].
    metadata
        ``dataset.toml`` fields other than ``synthetic``, ``units``, ``protocol`` and ``truth``
        (name, description, citation, provenance, species, muscle, fixed_parameters, ...).
    preset, values
        Parameter values: ``combination.parameters(preset, values)``.
    protocol
        Nominal ``t_on``, ``t_off``, ``t_end`` [s]; trial k uses ``t_on + d_on[k]``,
        ``t_off + d_off[k]``.
    dt
        Sampling interval [s]; samples at 0, dt, …, t_end.
    noise_sd
        Standard deviation of additive Gaussian force noise [N].
    on_delay, off_delay
        Ranges of the uniform switching delays [s].
    seed
        Seed of ``numpy.random.default_rng``.
    rtol
        Relative tolerance of :func:`musclebench.simulate.simulate_ice`.
    trial_protocols
        Trial id → any of ``t_on``, ``t_off``, ``t_end`` [s] for trials whose nominal
        protocol differs from ``protocol`` (recorded as the dataset's ``[trial_protocols]``;
        the delays apply to them as to the others, each trial is sampled up to its own t_end).

    Returns
    -------
    Dataset
        In memory (``path`` None); write it with :func:`musclebench.data.write_dataset`.
    """
    from ..registry import combination as _combination
    from ..simulate import Protocol, simulate_ice

    comb = _combination(*combination.split("/"))
    params = comb.parameters(preset, values)
    rng = np.random.default_rng(seed)
    ids = list(lengths)
    d_on = np.round(rng.uniform(*on_delay, size=len(ids)), 4)
    d_off = np.round(rng.uniform(*off_delay, size=len(ids)), 4)
    own = {tid: {k: float(v) for k, v in q.items()} for tid, q in (trial_protocols or {}).items()}
    unknown = [tid for tid in own if tid not in lengths]
    if unknown:
        raise ValueError(f"trial_protocols: no trial {unknown[0]!r} in lengths")
    trials, switching = [], {}
    for k, tid in enumerate(ids):
        prot = Protocol(**{**protocol, **own.get(tid, {})})
        n = int(round(prot.t_end / dt)) + 1
        times = np.round(np.arange(n) * dt, 9)
        times = times[times <= prot.t_end]
        t_on = round(prot.t_on + float(d_on[k]), 6)
        t_off = round(prot.t_off + float(d_off[k]), 6)
        res = simulate_ice(comb, params, float(lengths[tid]),
                           Protocol(t_on=t_on, t_off=t_off, t_end=prot.t_end), times=times,
                           rtol=rtol)
        force = np.round(res.F_MTC + rng.normal(0.0, noise_sd, size=times.size), 9)
        trials.append(Trial(tid, float(lengths[tid]), times, force))
        switching[tid] = {"t_on": t_on, "t_off": t_off}
    meta = dict(metadata)
    meta.update(
        synthetic=True,
        units={"time": "s", "force": "N", "length": "m"},
        protocol={k: float(v) for k, v in protocol.items()},
        **({"trial_protocols": own} if own else {}),
        truth={
            "combination": combination,
            "noise_sd": float(noise_sd),
            "seed": int(seed),
            "musclebench_version": __version__,
            "sample_rate": float(round(1.0 / dt, 9)),
            "rtol": float(rtol),
            "parameters": params.flat(),
            "switching": switching,
        },
    )
    if preset is not None:
        meta.setdefault("preset", preset)
    return Dataset(None, DatasetMetadata.model_validate(meta), tuple(trials))


def piglet_synthetic(seed: int = PIGLET_SEED) -> Dataset:
    """The embedded default: synthetic piglet ICEs (hatze/haeufle2014/haeufle2014, preset piglet).

    Eight MTC lengths of docs/model.md §7 (52.3 … 67.7 mm), nominal protocol 0.1/1.1/1.5 s, 1 kHz,
    noise sd 0.05 N, electro-mechanical delays of +3…+8 ms (on) and +2…+10 ms (off).
    """
    lengths = dict(zip((f"h{s}" for s in PIGLET_SUFFIXES), PIGLET_SIM_LENGTHS))
    metadata = {
        "name": "piglet-synthetic",
        "description": (
            "SYNTHETIC DATA, not a measurement: eight isometric contraction experiments (ICEs) "
            "of the piglet muscle-tendon complex simulated by musclebench with the combination "
            f"{PIGLET_COMBINATION} and the 'piglet' parameter preset at the MTC lengths "
            "52.3, 54.1, 56.0, 57.8, 61.5, 63.3, 66.4 and 67.7 mm, nominal stimulation "
            "0.1-1.1 s, 1.5 s in total, sampled at 1 kHz, with per-trial switching delays "
            "(t_on +3..+8 ms, t_off +2..+10 ms) and Gaussian force noise (sd 0.05 N). "
            "The generating model and every value are recorded in [truth]."
        ),
        "citation": "Synthetic; modelled on " + GUENTHER2007_CITATION,
        "licence": "BSD-3-Clause, like musclebench (generated by musclebench; no third-party data)",
        "provenance": (
            "Generated by musclebench (musclebench.data.synthetic.piglet_synthetic, "
            f"seed {seed}); regenerate byte for byte with "
            f"`musclebench datasets generate-piglet DEST --seed {seed}`."
        ),
        "species": "pig (piglet)",
        "muscle": "piglet muscle-tendon complex of Günther et al. (2007) (muscle not named in "
                  "the sources)",
        "preset": "piglet",
        "fixed_parameters": fixed_parameters("piglet", PIGLET_COMBINATION),
    }
    return synthetic_dataset(PIGLET_COMBINATION, lengths, metadata, preset="piglet", seed=seed)
