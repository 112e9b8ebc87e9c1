"""The compiled kernels against an independent implementation, for all 12 built-in combinations.

The oracle is ``benchmarks/_baseline_solve_ivp.py``: the model written plainly from the model
description with ``scipy.integrate.solve_ivp`` (RK45; Radau for the stiff undamped
combinations) and scipy's root finders, importing nothing from musclebench. At the eight piglet
lengths both must agree to 1e-4 N. Where the undamped exponential model is numerically singular
(the Zajac activation at the four shortest lengths: after switch-off F_SEE − F_PEE creeps
towards the eccentric asymptote until the CE velocity is no longer resolvable in double
precision; Hatze at 52.3 mm comes close enough to exhaust the step budget), musclebench must say
so with a clear error instead of a result.
"""
from __future__ import annotations

import sys

import numpy as np
import pytest

from musclebench.errors import SimulationError
from musclebench.simulate import simulate_ice

from conftest import PIGLET_LENGTHS, ROOT, make

sys.path.insert(0, str(ROOT / "benchmarks"))
from _baseline_solve_ivp import BaselineModel  # noqa: E402

ALL = [(a, e, s) for a in ("hatze", "zajac") for e in ("haeufle2014", "exponential")
       for s in ("haeufle2014", "constant-damping", "undamped")]
TIMES = np.round(np.arange(301) * 5e-3, 12)
#: (combination, length) where the undamped exponential model is numerically singular (Zajac,
#: four shortest lengths) or so close to it that the default step budget of 5000 runs out
#: (Hatze at 52.3 mm needs about 19 000 stiff steps)
SINGULAR = {(("zajac", "exponential", "undamped"), l) for l in PIGLET_LENGTHS[:4]}
SINGULAR.add((("hatze", "exponential", "undamped"), PIGLET_LENGTHS[0]))


@pytest.mark.slow
@pytest.mark.parametrize("combo", ALL, ids=["/".join(c) for c in ALL])
def test_kernel_matches_independent_baseline(combo):
    comb, p = make(*combo)
    oracle = BaselineModel(*combo)
    method = "Radau" if combo[2] == "undamped" else "RK45"
    worst = 0.0
    for l_mtc in PIGLET_LENGTHS:
        if (combo, l_mtc) in SINGULAR:
            with pytest.raises(SimulationError, match="integrator steps|ill-posed"):
                simulate_ice(comb, p, l_mtc, times=TIMES)
            continue
        ours = simulate_ice(comb, p, l_mtc, times=TIMES).F_MTC
        ref = oracle.simulate(l_mtc, TIMES, rtol=1e-10, method=method)["F_MTC"]
        worst = max(worst, float(np.max(np.abs(ours - ref))))
        assert np.max(np.abs(ours - ref)) <= 1e-4, (l_mtc, np.max(np.abs(ours - ref)))
    assert worst > 0.0  # two implementations never agree bit for bit
