"""Status codes of a composed ICE kernel and the layout of its ``info`` vector.

Plain integer constants: the template, the integrator and the sub-models' compiled laws read
them (numba treats them as compile-time constants), and :mod:`musclebench.simulate` reads them
to turn a status into a typed error that names the sub-model and what its law returned.

``LAW_RAISED`` is 0 on purpose: an exception raised by a law inside its compiled wrapper (a numba
C callback, :mod:`musclebench.kernel.abi`) cannot propagate; numba reports it to ``sys.unraisablehook`` and the
callback returns 0. With 0 meaning "raised", the integrator stops at the first such call instead
of taking the 0 for a valid result, and :mod:`musclebench.kernel.guard` recovers the exception.
Compare statuses only with these names, never with literal numbers.
"""
LAW_RAISED = 0         # an exception escaped a kernel function (see below)
OK = 1
ILL_POSED = 2          # an accepted state has no finite CE velocity balancing the forces
NO_EQUILIBRIUM = 3     # no static equilibrium at t = 0
STEP_FAILURE = 4       # step size underflow
STEP_BUDGET = 5        # more than max_steps accepted steps
BAD_ACTIVITY = 6       # activation.activity returned NaN, inf or q <= 0
BAD_DERIVATIVE = 7     # activation.derivative returned NaN or inf
BAD_ECCENTRIC = 8      # eccentric.force / hyperbola returned NaN, inf or a negative force
BAD_SEE = 9            # series.see_force returned NaN, inf or a negative force
BAD_SDE = 10           # series.sde_force returned NaN or inf
BAD_DAMPING = 11       # series.damping returned NaN, inf or a negative d_max
BAD_INITIAL = 12       # activation.initial_state returned NaN or inf
BAD_CORE = 13          # a core law (F_isom, F_PEE, Hill constants) returned NaN or inf
# the role contracts (docs/plugins.md), at the start of an ICE (a grid of states) or where it is
ECC_DISCONTINUOUS = 14  # eccentric branch at v -> 0+ is not q F_isom (not continuous at v = 0)
ECC_DECREASING = 15     # eccentric branch decreases with v (or its hyperbola has B_rel_e >= 0)
SEE_DECREASING = 16     # SEE force not zero up to the slack length, or decreasing
SDE_DECREASING = 17     # SDE force decreasing in the elongation rate (or R_SE outside [0, 1])
NOT_AT_REST = 18        # activation derivative at the initial state with sigma = 0 not zero
NOT_BALANCED = 19       # the force residual jumps across zero: no root (a law discontinuous in v)
# forward sensitivities
BAD_TANGENT = 20       # a sensitivity is not finite, or the force balance does not fall with v
SENS_STIFF = 21        # the stiff method could not carry the sensitivities (a stage system singular or not evaluable)

# info vector: where the run stopped and what it did
INFO_T = 0             # time of the failure [s]
INFO_L = 1             # l_CE there [m]
INFO_Q = 2             # activity there
INFO_STEPS = 3         # accepted steps (both methods)
INFO_VALUE = 4         # the offending value a law returned
INFO_STIFF_STEPS = 5   # accepted steps of the stiff (Radau IIA) method
INFO_RHS = 6           # right-hand-side evaluations
INFO_SIZE = 8
