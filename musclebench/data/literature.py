"""Facts about the piglet ICEs shared by the importer and the synthetic generator.

Sources: Günther, Schmitt & Wank (2007) Biol Cybern 97:63–79 (experiments, Fig. 7) and
Kleinbach et al. (2017) Biomed Eng Online 16:109 (simulated lengths, protocol, parameter card).
"""
from __future__ import annotations

#: Reference MTC length of the piglet ICEs [m] (node coordinates of Kleinbach's LS-DYNA decks).
PIGLET_L_REF = 0.0615
#: Relative lengths (× 100) of the eight measured ICEs, as in the digitised file names.
PIGLET_SUFFIXES = ("085", "088", "091", "094", "100", "103", "108", "110")
#: MTC lengths simulated by Kleinbach et al. (docs/model.md §7) [m], in the order above.
PIGLET_SIM_LENGTHS = (0.0523, 0.0541, 0.0560, 0.0578, 0.0615, 0.0633, 0.0664, 0.0677)
#: Nominal stimulation protocol [s].
PIGLET_PROTOCOL = {"t_on": 0.1, "t_off": 1.1, "t_end": 1.5}
#: The combination of the paper's reference results (docs/model.md §8): the default reference
#: model of the analyses and the generator of the embedded synthetic dataset.
REFERENCE_COMBINATION = ("hatze", "haeufle2014", "haeufle2014")

#: The "literature" parameters the seed paper kept fixed (SEE, PEE, F_max, l_opt, force–length);
#: the dynamic ones (CE concentric/eccentric, activation, damping, switching times) are fitted.
LITERATURE_PARAMETERS = (
    "ce.F_max", "ce.l_opt", "ce.dW_des", "ce.nu_des", "ce.dW_asc", "ce.nu_asc",
    "ce.L_PEE0", "ce.nu_PEE", "ce.F_PEE",
    "series.l_SEE0", "series.dU_nll", "series.dU_l", "series.dF_SEE0",
)

GUENTHER2007_CITATION = (
    "Günther M, Schmitt S, Wank V (2007). High-frequency oscillations as a consequence of "
    "neglected serial damping in Hill-type muscle models. Biol Cybern 97:63-79, "
    "doi:10.1007/s00422-007-0160-6. Parameter card and simulated lengths: Kleinbach C, "
    "Martynenko O, Promies J, Haeufle DFB, Fehr J, Schmitt S (2017). Implementation and "
    "validation of the extended Hill-type muscle model with robust routing capabilities in "
    "LS-DYNA for active human body models. Biomed Eng Online 16:109."
)


def fixed_parameters(preset: str = "piglet", combination: str = "/".join(REFERENCE_COMBINATION)
                     ) -> dict[str, float]:
    """Values of :data:`LITERATURE_PARAMETERS` in a registered preset."""
    from ..registry import combination as _combination

    flat = _combination(*combination.split("/")).parameters(preset).flat()
    return {name: flat[name] for name in LITERATURE_PARAMETERS}
