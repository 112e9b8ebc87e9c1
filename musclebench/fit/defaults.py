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
