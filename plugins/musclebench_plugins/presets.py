"""Literature parameter presets (values from docs/model.md §7).

Sources: Günther, Schmitt & Wank (2007) Biol Cybern 97:63 and Kleinbach et al. (2017) Biomed Eng
Online 16:109 (piglet); Haeufle et al. (2014) J Biomech 47:1531 (elbow); Kistemaker et al. (2006)
for Hatze's standard values; Kleinbach et al. (2017) cat soleus card.
"""
from musclebench import hookimpl
from musclebench.presets import Preset

_HATZE_STANDARD = {"m": 11.3, "c": 1.373e-4, "eta": 5.27e4, "k": 2.9, "nu": 3.0, "q0": 0.005}
_ZAJAC_KLEINBACH = {"q0": 1e-4, "tau": 0.025, "beta": 0.5}

PIGLET = Preset(
    "piglet",
    "piglet MTC of Günther et al. (2007) as carried by Kleinbach et al. (2017); "
    "Hatze standard values (Kistemaker et al. 2006)",
    {
        "ce": dict(F_max=30.0, l_opt=0.015, dW_des=0.14, nu_des=3.0, dW_asc=0.57, nu_asc=4.0,
                   A_rel0=0.1, B_rel0=1.0, L_PEE0=0.9, nu_PEE=2.5, F_PEE=1.0),
        "eccentric": dict(S_e=2.0, F_e=1.8),
        "series": dict(l_SEE0=0.045, dU_nll=0.1825, dU_l=0.073, dF_SEE0=60.0,
                       D_SE=0.3, R_SE=0.01),
        "activation:hatze": _HATZE_STANDARD,
        "activation:zajac": _ZAJAC_KLEINBACH,
    },
)

ELBOW = Preset(
    "elbow",
    "human elbow extensor, default of Haeufle et al. (2014)",
    {
        "ce": dict(F_max=1420.0, l_opt=0.092, dW_des=0.35, nu_des=1.5, dW_asc=0.35, nu_asc=3.0,
                   A_rel0=0.25, B_rel0=2.25, L_PEE0=0.9, nu_PEE=2.5, F_PEE=2.0),
        "eccentric": dict(S_e=2.0, F_e=1.5),
        "series": dict(l_SEE0=0.172, dU_nll=0.0425, dU_l=0.017, dF_SEE0=568.0,
                       D_SE=0.3, R_SE=0.01),
        "activation:hatze": _HATZE_STANDARD,
        "activation:zajac": _ZAJAC_KLEINBACH,
    },
)

CAT_SOLEUS = Preset(
    "cat-soleus",
    "cat soleus card 'moerl12' of Kleinbach et al. (2017)",
    {
        "ce": dict(F_max=10.0, l_opt=0.053, dW_des=0.35, nu_des=1.5, dW_asc=0.35, nu_asc=3.0,
                   A_rel0=0.07, B_rel0=0.2, L_PEE0=0.9, nu_PEE=2.5, F_PEE=2.0),
        "eccentric": dict(S_e=2.0, F_e=1.5),
        "series": dict(l_SEE0=0.060, dU_nll=0.0425, dU_l=0.017, dF_SEE0=4.0,
                       D_SE=0.3, R_SE=0.01),
        "activation:hatze": dict(_HATZE_STANDARD, m=22.54, q0=1e-4),
        "activation:zajac": _ZAJAC_KLEINBACH,
    },
)


@hookimpl
def register_presets(register):
    for preset in (PIGLET, ELBOW, CAT_SOLEUS):
        register(preset)
