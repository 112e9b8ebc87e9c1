"""Importers of published ICE data into the musclebench dataset format.

- :func:`import_guenther2007`: the digitised piglet ICEs of Günther, Schmitt & Wank (2007)
  Fig. 7 (eight ``33_isometric_piglet_guenther<XXX>.dat`` files; no licence stated).
- :func:`import_herzog2002`: the isometric reference trials of the cat soleus recordings of
  Herzog & Leonard (2002) (MIT-licensed copy by M. Millard), a reduced, documented import.

Neither importer copies source files anywhere but ``DEST``; every repair is explicit, counted,
returned in :class:`ImportReport` and recorded in ``dataset.toml`` (provenance and notes).
"""
from __future__ import annotations

import csv
import hashlib
import io
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import __version__
from ..errors import DatasetError
from .dataset import Dataset, PathLike, Trial, write_dataset
from .trials_csv import csv_fields_up_to, split_lines
from .literature import (
    GUENTHER2007_CITATION, PIGLET_L_REF, PIGLET_PROTOCOL, PIGLET_SUFFIXES, fixed_parameters,
)


@dataclass
class ImportReport:
    """What an importer did.

    Attributes
    ----------
    dataset
        The dataset as written to (and loaded back from) the destination.
    actions
        Human-readable lines, one per decision or repair.
    counts
        Per trial id: ``{"read": n, "out_of_order": n, "duplicates_dropped": n, "kept": n, ...}``.
    """

    dataset: Dataset
    actions: list[str] = field(default_factory=list)
    counts: dict[str, dict[str, int]] = field(default_factory=dict)


def _sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


# -- Günther et al. 2007 piglet ---------------------------------------------------------------
GUENTHER_PATTERN = "33_isometric_piglet_guenther{suffix}.dat"
#: Files whose digitised curve starts after the force rise began (baseline missing).
GUENTHER_LATE_START = ("085", "088", "091")


def _guenther_dir(src: PathLike) -> Path:
    p = Path(src)
    if (p / "isometric").is_dir() and not any(p.glob("33_isometric_piglet_guenther*.dat")):
        p = p / "isometric"
    return p


def _read_source(path: Path) -> bytes:
    """A source file's bytes: regular files only, size-limited (DatasetError otherwise)."""
    from .dataset import read_input

    try:
        raw = read_input(path, path.name)
        raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise DatasetError([f"{path.name}: not UTF-8 text ({exc})"], path.parent) from None
    except ValueError as exc:
        raise DatasetError([str(exc)], path.parent) from None
    except OSError as exc:
        raise DatasetError([f"{path.name}: cannot read: {exc}"], path.parent) from None
    if not raw.strip():
        raise DatasetError([f"{path.name}: file is empty"], path.parent)
    return raw


def _read_guenther_file(path: Path) -> tuple[np.ndarray, np.ndarray, bytes]:
    raw = _read_source(path)
    lines = split_lines(raw.decode("utf-8"))
    problems = []
    if not lines or lines[0].split() != ["time", "force"]:
        problems.append(f"{path.name} line 1: expected header 'time<TAB>force', got "
                        f"{lines[0] if lines else ''!r}")
    t, f = [], []
    for i, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        parts = line.split()
        try:
            a, b = (float(x) for x in parts)
        except ValueError:
            problems.append(f"{path.name} line {i}: expected two numbers, got {line!r}")
            continue
        if not (math.isfinite(a) and math.isfinite(b)):
            problems.append(f"{path.name} line {i}: NaN or infinite value")
            continue
        t.append(a)
        f.append(b)
    if problems:
        raise DatasetError(problems, path.parent)
    return np.array(t), np.array(f), raw


def import_guenther2007(src: PathLike, dest: PathLike) -> ImportReport:
    """Import the digitised piglet ICEs of Günther et al. (2007) Fig. 7.

    Parameters
    ----------
    src
        The ``isometric`` directory of ``guenther2007-piglet`` or its parent.
    dest
        Dataset directory to write.

    Notes
    -----
    - MTC length = suffix / 100 × 61.5 mm (Kleinbach's reference length); trial ids ``h085`` …
    - Irregular spacing is kept as digitised.
    - Points out of time order (108, 110) are sorted (stable sort) and exact duplicate points
      are dropped; remaining equal times with different forces would be an error.
    - 085/088/091 start after the rise began; 110 ends early at 1.215 s: kept, flagged in
      ``notes`` and ``provenance``.
    - Nominal protocol 0.1/1.1/1.5 s; preset ``piglet``; the literature parameters fixed.
    """
    d = _guenther_dir(src)
    missing = [GUENTHER_PATTERN.format(suffix=s) for s in PIGLET_SUFFIXES
               if not (d / GUENTHER_PATTERN.format(suffix=s)).is_file()]
    if missing:
        raise DatasetError([f"missing source file {m}" for m in missing]
                           + [f"(expected the eight digitised files in {d}, or its "
                              "'isometric' sub-directory)"], d)
    actions: list[str] = []
    counts: dict[str, dict[str, int]] = {}
    trials, notes, sources = [], {}, []
    for s in PIGLET_SUFFIXES:
        name = GUENTHER_PATTERN.format(suffix=s)
        t, f, raw = _read_guenther_file(d / name)
        tid = f"h{s}"
        n_read = t.size
        out_of_order = int(np.sum(np.diff(t) < 0))
        order = np.argsort(t, kind="stable")
        t, f = t[order], f[order]
        keep = np.ones(t.size, bool)
        keep[1:] = ~((t[1:] == t[:-1]) & (f[1:] == f[:-1]))
        dups = int(np.sum(~keep))
        t, f = t[keep], f[keep]
        clash = np.nonzero(t[1:] == t[:-1])[0]
        if clash.size:
            raise DatasetError([f"{name}: {clash.size} time(s) appear twice with different "
                                f"forces, e.g. t = {t[clash[0]]!r} s; not repaired"], d)
        l_mtc = round(int(s) / 100 * PIGLET_L_REF, 9)
        counts[tid] = {"read": n_read, "out_of_order": out_of_order,
                       "duplicates_dropped": dups, "kept": int(t.size)}
        sources.append(f"{name} (sha256 {_sha256(raw)[:16]}…)")
        line = (f"{name} -> trial {tid}: l_mtc = {s}/100 x 61.5 mm = {l_mtc * 1000:.3f} mm, "
                f"{n_read} points read, irregular spacing kept "
                f"(dt {np.min(np.diff(t)) * 1000:.3g}..{np.max(np.diff(t)) * 1000:.3g} ms)")
        if out_of_order:
            line += (f"; {out_of_order} point(s) out of time order: sorted by time, "
                     f"{dups} exact duplicate(s) dropped")
        line += f"; {t.size} kept, t {t[0]:.4g}..{t[-1]:.4g} s"
        actions.append(line)
        remarks = []
        if s in GUENTHER_LATE_START:
            remarks.append(f"starts at {t[0]:.4g} s, after the force rise began (baseline "
                           "before stimulation not digitised); data kept")
        if out_of_order:
            remarks.append(f"{out_of_order} digitised point(s) out of time order were sorted; "
                           f"{dups} exact duplicate(s) dropped")
        if t[-1] < PIGLET_PROTOCOL["t_end"] - 0.1:
            remarks.append(f"ends early at {t[-1]:.4g} s (the relaxation is incomplete); kept")
            actions.append(f"  {tid} ends early at {t[-1]:.4g} s: kept as is")
        if s in GUENTHER_LATE_START:
            actions.append(f"  {tid} starts at {t[0]:.4g} s after the rise began: flagged in "
                           "notes, data kept")
        if remarks:
            notes[tid] = "; ".join(remarks)
        trials.append(Trial(tid, l_mtc, t, f))
    actions.append("protocol: nominal t_on 0.1 s, t_off 1.1 s, t_end 1.5 s (Kleinbach's LS-DYNA "
                   "decks); preset piglet; literature parameters (SEE, PEE, F_max, l_opt, "
                   "force-length) held fixed")
    licence = ("NONE STATED. Numbers read off a published figure (digitised by M. Millard); "
               "nobody has granted reuse rights explicitly. Use as reference and test data, cite "
               "Günther et al. 2007 (and Kleinbach et al. 2017 / Millard et al. 2024), do not "
               "present them as your own data and do not redistribute them with musclebench.")
    meta = {
        "name": "guenther2007-piglet",
        "description": (
            "Measured isometric contraction experiments (ICEs) of the piglet muscle-tendon "
            "complex at eight MTC lengths (0.85-1.10 x 61.5 mm), digitised from Günther, "
            "Schmitt & Wank (2007) Fig. 7. WARNING: no licence covers these digitised curves "
            "(see 'licence')."
        ),
        "synthetic": False,
        "citation": GUENTHER2007_CITATION + (" Digitised by M. Millard, "
                                             "github.com/mjhmilla/SingleMuscleSimulationsLSDYNA."),
        "licence": licence,
        "provenance": (
            "Source: github.com/mjhmilla/SingleMuscleSimulationsLSDYNA commit "
            "4caa9cad684877147a11d63dafc995fc0d2d7fa7, ReferenceExperiments/isometric/. "
            f"Imported by musclebench {__version__} (musclebench datasets import-digitized) "
            "from: " + ", ".join(sources) + ". "
            "MTC length = file suffix/100 x 61.5 mm (reference length from the node "
            "coordinates of Kleinbach's isometric_hXXX.k decks). Irregular digitised spacing "
            "kept. Points out of time order (h108, h110) sorted by time, exact duplicates "
            "dropped (counts in notes). h085, h088 and h091 start after the force rise began "
            "(baseline missing); h110 ends at 1.215 s; both kept as digitised. Protocol is the "
            "nominal one of the LS-DYNA simulations (on 0.1 s, off 1.1 s, 1.5 s in total); "
            "the actual switching times are unknown."
        ),
        "species": "pig (piglet)",
        "muscle": "piglet muscle-tendon complex of Günther et al. (2007) (muscle not named in "
                  "the sources)",
        "preset": "piglet",
        "units": {"time": "s", "force": "N", "length": "m"},
        "protocol": dict(PIGLET_PROTOCOL),
        "fixed_parameters": fixed_parameters("piglet"),
        "notes": notes,
    }
    ds = write_dataset((meta, trials), dest)
    actions.append(f"wrote {len(trials)} trials, {ds.n_points} points to {dest}")
    actions.append("note: no licence covers these digitised curves; do not commit or "
                   "redistribute DEST (see its dataset.toml 'licence')")
    return ImportReport(ds, actions, counts)


# -- Herzog & Leonard 2002 cat soleus ---------------------------------------------------------
#: Isometric reference trials per source file (SOURCE.md): (trial number, nominal L [mm]).
HERZOG_ISOMETRIC = {
    "dataHerzogLeonard2002Figure5.dat": (("31", 0.0), ("32", 9.0)),
    "dataHerzogLeonard2002Figure7A.dat": (("43", 0.0), ("44", 9.0)),
    "dataHerzogLeonard2002Figure7B.dat": (("51", 0.0), ("52", 9.0)),
    "dataHerzogLeonard2002Figure7C.dat": (("59", 0.0), ("60", 9.0)),
}
#: ASSUMED reference MTC length at L = 0 [m]: l_SEE0 (0.060) + l_opt (0.053) of the
#: cat-soleus preset. The recordings give length only relative to an unknown reference.
HERZOG_L_REF = 0.113
#: Stimulation onset [s] (≈0.95 s per the key-point file).
HERZOG_T_ON = 0.95
#: End of the imported window [s]: before the earliest switch-off (≈7.5 s, Figure 7C trials).
HERZOG_T_END = 7.0
#: Largest accepted spread of the recorded length within an isometric trial [mm].
HERZOG_MAX_LENGTH_SPREAD = 0.5


def _read_herzog(path: Path) -> tuple[list[str], np.ndarray, bytes]:
    raw = _read_source(path)
    try:
        with csv_fields_up_to():
            rows = list(csv.reader(io.StringIO(raw.decode("utf-8"), newline=None)))
    except csv.Error as exc:
        raise DatasetError([f"{path.name}: not readable as CSV: {exc}"], path.parent) from None
    header = [h.strip() for h in rows[0]]
    problems = []
    data = []
    for i, r in enumerate(rows[1:], start=2):
        if not r:
            continue
        try:
            vals = [float(x) for x in r]
        except ValueError:
            problems.append(f"{path.name} line {i}: non-numeric value in {r!r}")
            continue
        if len(vals) != len(header):
            problems.append(f"{path.name} line {i}: {len(vals)} fields, header has {len(header)}")
            continue
        data.append(vals)
    if problems:
        raise DatasetError(problems, path.parent)
    return header, np.array(data), raw


def import_herzog2002(src: PathLike, dest: PathLike, t_end: float = HERZOG_T_END
                      ) -> ImportReport:
    """Import the eight isometric reference trials of Herzog & Leonard (2002), cat soleus.

    A reduced import: only the isometric trials (F31/F32, F43/F44, F51/F52, F59/F60), only
    0 ≤ t ≤ ``t_end`` (default 7.0 s, while stimulation is still on in every trial).

    Parameters
    ----------
    src
        The ``herzog-leonard2002-cat-soleus`` directory.
    dest
        Dataset directory to write.
    t_end
        End of the imported window [s]; at most 7.5 s (earliest switch-off).

    Notes
    -----
    - l_MTC = 0.113 m + L (nominal L = 0 or 9 mm). The 0.113 m reference (l_SEE0 + l_opt of
      the cat-soleus preset) is an ASSUMPTION: the recordings give only length changes.
    - Protocol: t_on = 0.95 s (nominal, from the key points); t_off = t_end because the
      window ends before the per-trial switch-off (≈7.5-10 s), which is thus not modelled.
    - No parameters are held fixed: the cat-soleus preset (F_max 10 N) is another animal's
      card and these trials reach 21-33 N; it only supplies start values.
    """
    if not (HERZOG_T_ON < t_end <= 7.5):
        raise DatasetError([f"t_end = {t_end} s must be in ({HERZOG_T_ON}, 7.5] s (before the "
                            "earliest switch-off)"], src)
    d = Path(src)
    missing = [n for n in HERZOG_ISOMETRIC if not (d / n).is_file()]
    if missing:
        raise DatasetError([f"missing source file {m}" for m in missing], d)
    actions, counts, trials, notes, sources = [], {}, [], {}, []
    for fname, pairs in HERZOG_ISOMETRIC.items():
        header, data, raw = _read_herzog(d / fname)
        sources.append(f"{fname} (sha256 {_sha256(raw)[:16]}…)")
        try:
            t = data[:, header.index("Time (s)")]
        except ValueError:
            raise DatasetError([f"{fname} line 1: no 'Time (s)' column"], d) from None
        window = (t >= 0) & (t <= t_end + 1e-9)
        for num, nominal in pairs:
            fcol, lcol = f"F{num} (N)", f"L{num} (mm)"
            if fcol not in header or lcol not in header:
                raise DatasetError([f"{fname} line 1: missing column {fcol!r} or {lcol!r}"], d)
            force = data[:, header.index(fcol)][window]
            length = data[:, header.index(lcol)][window]
            spread = float(length.max() - length.min())
            if spread > HERZOG_MAX_LENGTH_SPREAD or abs(np.median(length) - nominal) > 0.5:
                raise DatasetError([f"{fname}: trial F{num} length varies "
                                    f"{length.min():.3f}..{length.max():.3f} mm; not the "
                                    f"isometric trial at {nominal:g} mm"], d)
            tid = f"F{num}"
            l_mtc = round(HERZOG_L_REF + nominal / 1000, 12)
            counts[tid] = {"read": int(t.size), "kept": int(window.sum()),
                           "dropped_after_window": int(t.size - window.sum())}
            actions.append(
                f"{fname} columns F{num}/L{num} -> trial {tid}: L nominal {nominal:g} mm "
                f"(recorded {length.min():+.3f}..{length.max():+.3f} mm, mean "
                f"{length.mean():+.4f} mm), l_mtc = {l_mtc * 1000:.1f} mm; "
                f"{window.sum()} of {t.size} samples kept (0..{t_end:g} s)")
            note = (f"isometric at L = {nominal:g} mm (recorded {length.min():+.3f}.."
                    f"{length.max():+.3f} mm, mean {length.mean():+.4f} mm); from {fname}")
            if fname.endswith("Figure5.dat"):
                note += "; force appears offset-corrected to 0 N before stimulation"
            notes[tid] = note
            trials.append(Trial(tid, l_mtc, np.round(t[window], 9), force))
    actions.append(f"protocol: t_on {HERZOG_T_ON} s (nominal), t_off = t_end = {t_end:g} s: the "
                   "window ends before the per-trial switch-off, relaxation not imported")
    actions.append(f"l_MTC reference {HERZOG_L_REF * 1000:.0f} mm at L = 0 is an ASSUMPTION "
                   "(l_SEE0 + l_opt of the cat-soleus preset)")
    meta = {
        "name": "herzog-leonard2002-cat-soleus-isometric",
        "description": (
            "Measured isometric reference contractions of cat soleus in situ (Herzog & Leonard "
            "2002), 8 trials at two lengths (L = 0 and +9 mm), 100 Hz. REDUCED IMPORT: only the "
            f"isometric trials and only 0..{t_end:g} s (rise and plateau; stimulation still on). "
            f"ASSUMED absolute length: l_MTC = {HERZOG_L_REF} m + L (the recordings give length "
            "changes only)."
        ),
        "synthetic": False,
        "citation": ("Herzog W, Leonard TR (2002). Force enhancement following stretching of "
                     "skeletal muscle: a new mechanism. J Exp Biol 205:1275-1283. Data copy: "
                     "M. Millard, github.com/mjhmilla/DigitizedMusculotendonData."),
        "licence": "MIT, (c) 2024 mjhmilla (DigitizedMusculotendonData LICENSE)",
        "provenance": (
            "Source: github.com/mjhmilla/DigitizedMusculotendonData commit "
            "3ef51196587a77e4059328f1db5320500de91ad8, data/cat/forceVelocity/. Imported by "
            f"musclebench {__version__} (musclebench datasets import-herzog) from: "
            + ", ".join(sources) + ". Isometric columns F31/F32 (Figure5), F43/F44 (7A), "
            "F51/F52 (7B), F59/F60 (7C); nominal L 0 or 9 mm (recorded length varies by about "
            f"+-0.1 mm); window 0..{t_end:g} s. Reference length {HERZOG_L_REF} m at L = 0 "
            "assumed (cat-soleus preset l_SEE0 0.060 m + l_opt 0.053 m). Stimulation on at "
            f"about {HERZOG_T_ON} s (nominal, key-point file; actual onset 0.95-0.98 s); the "
            "switch-off (7.5-10 s, per trial) lies outside the window, so protocol t_off = t_end."
        ),
        "species": "cat",
        "muscle": "soleus",
        "preset": "cat-soleus",
        "units": {"time": "s", "force": "N", "length": "m"},
        "protocol": {"t_on": HERZOG_T_ON, "t_off": float(t_end), "t_end": float(t_end)},
        "fixed_parameters": {},
        "notes": notes,
    }
    ds = write_dataset((meta, trials), dest)
    actions.append(f"wrote {len(trials)} trials, {ds.n_points} points to {dest}")
    return ImportReport(ds, actions, counts)
