"""Default settings of a fit: the one home of each number that the library, the comparison
and the command line share. No imports, so the CLI can read them without loading the fitter.
"""

#: Starts of the multi-start (start 0 from the preset or dataset values, the others drawn
#: within the bounds; docs/fitting.md).
DEFAULT_STARTS = 4
#: Residual evaluations per run of the local optimiser (a start is up to 1 + RESTARTS runs).
DEFAULT_MAX_NFEV = 60
#: Switching times are fitted within [nominal − before, nominal + after] [s].
DEFAULT_WINDOW = (0.05, 0.05)
#: Default budget of the adaptive multi-start, in multiples of the starts.
MAX_STARTS_FACTOR = 4
#: Adaptive multi-start: converged starts that must reach a fit's best SSE (within
#: ``SAME_OPTIMUM_RTOL``) before it needs no further starts; the verdict says which fits it
#: relies on fall short of it.
AGREE = 3
#: A comparison's first round runs each start once; a fit then counts as far *behind* (not
#: refined further, shown as ``behind``) when, even with its SSE cut by ``POLISH_GAIN`` — far
#: more than refining a start ever gains — its corrected AIC would still be more than
#: ``BEHIND_DELTA`` above the best (Akaike weight below e^-5 of the leader's), and the verdict
#: does not rest on it (the best fit of one of its sub-models is refined whatever its ΔAIC).
BEHIND_DELTA = 10.0
POLISH_GAIN = 0.5
#: Warm starts of a refined fit: the optima of this many neighbouring combinations (those
#: sharing two of its three sub-models), the best first.
WARM_STARTS = 2
