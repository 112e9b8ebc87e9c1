"""Forward-mode differentiation of the laws (musclebench.kernel.autodiff).

Independent expectations only: central finite differences of the law itself along random
directions in every input (states, velocities, every parameter field), derivatives written out
by hand for closed forms and for small synthetic functions, and the laws' own outputs for the
primal (which must be bit for bit the law's, uncompiled and under numba).
"""
from __future__ import annotations

import importlib
import importlib.util
import inspect
import math
import sys
import zlib
from collections import namedtuple
from pathlib import Path

import numba
import numpy as np
import pytest

import musclebench as mb
from musclebench.kernel import autodiff
from musclebench.kernel import status
from musclebench.kernel.autodiff import Differentiator, NotDifferentiable, jvp_name, tangent
from musclebench.kernel.laws import fingerprint, jittable, laws_of
from musclebench.model import elements
from musclebench.model.combination import Combination
from musclebench.registry import get_registry

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = {
    "musclebench_asymmetric_activation":
        ROOT / "examples/musclebench-asymmetric-activation/src/musclebench_asymmetric_activation",
    "musclebench_tanh_eccentric":
        ROOT / "examples/musclebench-tanh-eccentric/src/musclebench_tanh_eccentric",
    "musclebench_eyring_series":
        ROOT / "examples/musclebench-eyring-series/src/musclebench_eyring_series",
}


def _example(module: str):
    """An example plugin's module: the installed one, else imported from examples/ by path."""
    if module in sys.modules:
        return sys.modules[module]
    try:
        return importlib.import_module(module)
    except ImportError:
        spec = importlib.util.spec_from_file_location(module, EXAMPLES[module] / "__init__.py")
        mod = importlib.util.module_from_spec(spec)
        sys.modules[module] = mod
        spec.loader.exec_module(mod)
        return mod


def _submodels():
    """(role, sub-model) of every built-in and of the three example plugins."""
    reg = get_registry()
    out = []
    for role in ("activation", "eccentric", "series"):
        for name, sub in sorted(reg.submodels[role].items()):
            if type(sub).__module__.startswith("musclebench_plugins."):
                out.append((role, sub))
    out.append(("activation", _example("musclebench_asymmetric_activation")
                .AsymmetricActivation()))
    out.append(("eccentric", _example("musclebench_tanh_eccentric").TanhEccentric()))
    out.append(("series", _example("musclebench_eyring_series").EyringSeries()))
    return out


def _params(role, sub):
    """The piglet values of the core and of ``sub``, as a full model's parameters."""
    reg = get_registry()
    parts = {"activation": reg.get("activation", "zajac"),
             "eccentric": reg.get("eccentric", "haeufle2014"),
             "series": reg.get("series", "haeufle2014")}
    parts[role] = sub
    return Combination(parts["activation"], parts["eccentric"], parts["series"],
                       presets=reg.presets).parameters("piglet")


def record(model):
    """A parameter model as the named tuple the kernel passes (kernel/compose.py ``unpack``)."""
    fields = list(type(model).model_fields)
    return namedtuple(type(model).__name__, fields)(*[float(getattr(model, f)) for f in fields])


CORE = {"f_isom": elements.f_isom, "f_pee": elements.f_pee,
        "hill_constants": elements.hill_constants, "pee_stiffness": elements.pee_stiffness,
        "f_ce_concentric": elements.f_ce_concentric, "hyperbola_force": elements.hyperbola_force,
        "v_max": elements.v_max}


def _law_cases():
    cases = []
    for role, sub in _submodels():
        for lname, f in laws_of(sub).items():
            if f is not None:
                cases.append(pytest.param(role, sub, lname, f, id=f"{role}:{sub.name}.{lname}"))
    for lname, f in CORE.items():
        cases.append(pytest.param("core", None, lname, f, id=f"core.{lname}"))
    return cases


LAW_CASES = _law_cases()


def _points(role, sub, f, params, rng, n=24):
    """``n`` argument tuples of ``f`` spanning its branches, away from its kinks (FD needs a
    smooth neighbourhood), with records built from ``params`` (namedtuples)."""
    ce = record(params.ce)
    own = record(params.group(role)) if role != "core" else None
    names = list(inspect.signature(f).parameters)
    l_opt = ce.l_opt
    pts = []
    for i in range(n):
        args = []
        for name in names:
            if name == "x":
                if sub.name == "hatze":
                    args.append((rng.uniform(0.01, 1.0),))
                else:
                    args.append((rng.uniform(0.02, 0.98),))
            elif name == "sigma":
                args.append(float(i % 2))
            elif name == "l_ce":
                # both limbs of F_isom, both sides of l_opt (Hill constants) and of the PEE slack
                while True:
                    l = l_opt * rng.uniform(0.4, 1.7)
                    if abs(l / l_opt - 1.0) > 1e-3 and abs(l / (ce.L_PEE0 * l_opt) - 1) > 1e-3:
                        break
                args.append(l)
            elif name == "l_see":
                l0 = own.l_SEE0
                lo, hi = [(0.9, 0.999), (1.001, 1.17), (1.2, 1.6)][i % 3]  # slack, toe, linear
                args.append(l0 * rng.uniform(lo, hi))
            elif name == "v":
                args.append(rng.uniform(1e-3, 0.5))  # eccentric laws: lengthening, v > 0
            elif name == "dv":
                args.append(rng.uniform(-0.3, 0.3))  # SEE elongation rate, both signs
            elif name == "f_ce_pee":
                args.append(rng.uniform(1.0, 40.0))
            elif name == "q":
                args.append(rng.uniform(0.02, 1.0))
            elif name == "qf":
                args.append(rng.uniform(0.02, 1.0))
            elif name == "fisom":
                args.append(rng.uniform(0.05, 1.0))
            elif name == "a_rel":
                args.append(rng.uniform(0.02, 0.1))
            elif name == "b_rel":
                args.append(rng.uniform(0.4, 1.0))
            elif name == "l_opt":
                args.append(l_opt)
            elif name == "ce":
                args.append(ce)
            elif name == "p":
                args.append(own)
            else:  # pragma: no cover - a law with a new argument needs a generator here
                raise AssertionError(f"no point generator for argument {name!r} of {f}")
        if f is elements.hyperbola_force:  # concentric side, v <= 0 (v < 0 here)
            args[0] = -rng.uniform(1e-3, 0.1)
        if f is elements.f_ce_concentric:
            args[0] = -rng.uniform(1e-3, 0.1)
        pts.append(tuple(args))
    return pts


def _direction(a, rng):
    """A random tangent of ``a``: each float perturbed in proportion to its magnitude."""
    if isinstance(a, tuple) and hasattr(a, "_fields"):
        return type(a)(*[_direction(v, rng) for v in a])
    if isinstance(a, tuple):
        return tuple(_direction(v, rng) for v in a)
    return rng.uniform(-1.0, 1.0) * (abs(a) if a != 0.0 else 1.0)


def _shift(a, d, h):
    if isinstance(a, tuple) and hasattr(a, "_fields"):
        return type(a)(*[_shift(x, y, h) for x, y in zip(a, d)])
    if isinstance(a, tuple):
        return tuple(_shift(x, y, h) for x, y in zip(a, d))
    return a + h * d


def _flat(o):
    if isinstance(o, tuple):
        return [z for x in o for z in _flat(x)]
    return [float(o)]


H = 1e-5  # relative step of the central differences (the directions scale with each input)


def _central(f, args, dirs, h):
    up = f(*[_shift(a, d, h) for a, d in zip(args, dirs)])
    down = f(*[_shift(a, d, -h) for a, d in zip(args, dirs)])
    return [(u - w) / (2 * h) for u, w in zip(_flat(up), _flat(down))]


def central_difference(f, args, dirs, h=H):
    """Richardson-extrapolated central differences, (4 D(h/2) − D(h))/3: truncation error
    O(h⁴) (≈ 1e-20 times the output's scale for smooth laws; still ≪ 1e-7 where the law is as
    steep as F_isom far down its descending limb), rounding O(eps/h) ≈ 1e-11."""
    coarse, fine = _central(f, args, dirs, h), _central(f, args, dirs, h / 2)
    return [(4 * b - a) / 3 for a, b in zip(coarse, fine)]


def assert_matches_fd(f, t, args, dirs, tol=1e-7):
    """The tangent against the differences, to ``tol`` of the output's scale (the largest of the
    value, the difference quotient and the tangent): a wide margin over the error of the
    differences, and still far below any wrong or missing term."""
    out, out_d = t(*args, *dirs)
    fd = central_difference(f, args, dirs)
    vals, ads = _flat(out), _flat(out_d)
    assert len(ads) == len(vals) == len(fd)
    for v, ad, fdv in zip(vals, ads, fd):
        scale = max(abs(v), abs(fdv), abs(ad))
        assert abs(ad - fdv) <= tol * scale, (f.__qualname__, args, ad, fdv)
    return out, out_d


@pytest.mark.parametrize("role,sub,lname,f", LAW_CASES)
def test_law_tangent_matches_central_differences_and_primal_is_exact(role, sub, lname, f):
    params = _params(role, sub) if sub is not None else _params("series", get_registry().get(
        "series", "haeufle2014"))
    rng = np.random.default_rng(zlib.crc32(f"{role}:{getattr(sub, 'name', '')}.{lname}".encode()))
    t = tangent(f)
    for args in _points(role, sub, f, params, rng):
        for _ in range(2):  # two random directions per point
            dirs = tuple(_direction(a, rng) for a in args)
            out, _ = assert_matches_fd(f, t, args, dirs)
            assert out == f(*args)
            assert type(out) is type(f(*args))


@pytest.mark.parametrize("role,sub,lname,f", LAW_CASES)
def test_law_tangent_with_pydantic_records(role, sub, lname, f):
    """Uncompiled, the records may be the pydantic parameter models; the tangent records are
    then instances of the same model (built without validation: tangents are not values)."""
    params = _params(role, sub) if sub is not None else _params("series", get_registry().get(
        "series", "haeufle2014"))
    rng = np.random.default_rng(7)
    t = tangent(f)
    models = {"ce": params.ce, "p": params.group(role) if role != "core" else None}
    for args in _points(role, sub, f, params, rng, n=6):
        names = list(inspect.signature(f).parameters)
        dirs = tuple(_direction(a, rng) for a in args)
        nt_out = t(*args, *dirs)
        py_args = tuple(models[n] if n in ("ce", "p") else a for n, a in zip(names, args))
        py_dirs = tuple(type(models[n]).model_construct(**d._asdict()) if n in ("ce", "p")
                        else d for n, d in zip(names, dirs))
        out, out_d = t(*py_args, *py_dirs)
        assert out == f(*py_args)
        assert _flat(out) == _flat(nt_out[0]) and _flat(out_d) == _flat(nt_out[1])


# ---- closed forms by hand ------------------------------------------------------------------------
def _unit(rec, field, value=1.0):
    return type(rec)(*[value if k == field else 0.0 for k in rec._fields])


def _zero(rec):
    return type(rec)(*[0.0] * len(rec._fields))


def test_zajac_derivative_by_hand():
    """dq/dt = [σ − σ(1 − β)(q − q0) − β(q − q0)]/τ: d/dτ = −(dq/dt)/τ,
    d/dβ = (σ − 1)(q − q0)/τ, d/dq = −(σ(1 − β) + β)/τ."""
    reg = get_registry()
    zajac = reg.get("activation", "zajac")
    f = laws_of(zajac)["derivative"]
    params = _params("activation", zajac)
    ce, p = record(params.ce), record(params.activation)
    t = tangent(f)
    for sigma in (0.0, 1.0):
        q = 0.37
        rate = (sigma - sigma * (1 - p.beta) * (q - p.q0) - p.beta * (q - p.q0)) / p.tau
        out, d_tau = t((q,), sigma, 0.015, ce, p, (0.0,), 0.0, 0.0, _zero(ce), _unit(p, "tau"))
        assert out == (rate,)
        assert d_tau[0] == pytest.approx(-rate / p.tau, rel=1e-14)
        _, d_beta = t((q,), sigma, 0.015, ce, p, (0.0,), 0.0, 0.0, _zero(ce), _unit(p, "beta"))
        assert d_beta[0] == pytest.approx((sigma - 1) * (q - p.q0) / p.tau, rel=1e-14, abs=1e-300)
        _, d_q = t((q,), sigma, 0.015, ce, p, (1.0,), 0.0, 0.0, _zero(ce), _zero(p))
        assert d_q[0] == pytest.approx(-(sigma * (1 - p.beta) + p.beta) / p.tau, rel=1e-14)


def test_see_force_by_hand():
    """Linear region: dF/dℓ = ΔF_SEE0/(ΔU_l ℓ_SEE0), dF/dΔF_SEE0 = 1 + (ℓ − ℓ_nll)/(ΔU_l ℓ_SEE0);
    toe region: dF/dℓ = ν F/(ℓ − ℓ_SEE0) with ν = ΔU_nll/ΔU_l; slack: 0."""
    series = get_registry().get("series", "haeufle2014")
    f = laws_of(series)["see_force"]
    p = record(_params("series", series).series)
    t = tangent(f)
    l_nll = (1 + p.dU_nll) * p.l_SEE0
    l = 1.3 * p.l_SEE0
    _, d = t(l, p, 1.0, _zero(p))
    assert d == pytest.approx(p.dF_SEE0 / (p.dU_l * p.l_SEE0), rel=1e-14)
    _, d = t(l, p, 0.0, _unit(p, "dF_SEE0"))
    assert d == pytest.approx(1 + (l - l_nll) / (p.dU_l * p.l_SEE0), rel=1e-14)
    l = 1.1 * p.l_SEE0
    force, d = t(l, p, 1.0, _zero(p))
    assert d == pytest.approx(p.dU_nll / p.dU_l * force / (l - p.l_SEE0), rel=1e-12)
    assert t(0.9 * p.l_SEE0, p, 1.0, _unit(p, "l_SEE0")) == (0.0, 0.0)


def test_hatze_activity_by_hand_at_the_preset_exponent():
    """q = (q0 + g)/(1 + g), g = (ργ)^ν: dq/dq0 = 1/(1 + g) and
    dq/dν = (1 − q0) g ln(ργ)/(1 + g)², at the preset ν = 3.0 exactly, where ``power`` takes its
    ``x * x * x`` fast path (whose own derivative in ν would be 0: the == rule)."""
    hatze = get_registry().get("activation", "hatze")
    f = laws_of(hatze)["activity"]
    params = _params("activation", hatze)
    ce, p = record(params.ce), record(params.activation)
    assert p.nu == 3.0
    gamma, l = 0.4, 0.013
    rel = l / ce.l_opt
    rho = p.c * p.eta * (p.k - 1) / (p.k - rel) * rel
    g = (rho * gamma) ** 3
    t = tangent(f)
    q, d_nu = t((gamma,), l, ce, p, (0.0,), 0.0, _zero(ce), _unit(p, "nu"))
    assert q == f((gamma,), l, ce, p)
    assert d_nu == pytest.approx((1 - p.q0) * g * math.log(rho * gamma) / (1 + g) ** 2,
                                 rel=1e-12)
    _, d_q0 = t((gamma,), l, ce, p, (0.0,), 0.0, _zero(ce), _unit(p, "q0"))
    assert d_q0 == pytest.approx(1 / (1 + g), rel=1e-14)
    _, d_gamma = t((gamma,), l, ce, p, (1.0,), 0.0, _zero(ce), _zero(p))
    assert d_gamma == pytest.approx((1 - p.q0) * 3 * g / gamma / (1 + g) ** 2, rel=1e-12)


def test_f_pee_slope_by_hand():
    """dF_PEE/dℓ = ν K_PEE (ℓ − L_PEE0 ℓ_opt)^(ν − 1) beyond the slack length, 0 below."""
    ce = record(mb.combination("zajac", "haeufle2014", "haeufle2014").parameters("piglet").ce)
    k = ce.F_PEE * ce.F_max / (ce.l_opt * (ce.dW_des + 1 - ce.L_PEE0)) ** ce.nu_PEE
    t = tangent(elements.f_pee)
    l = 1.1 * ce.l_opt
    _, d = t(l, ce, 1.0, _zero(ce))
    assert d == pytest.approx(ce.nu_PEE * k * (l - ce.L_PEE0 * ce.l_opt) ** (ce.nu_PEE - 1),
                              rel=1e-12)
    assert t(0.8 * ce.l_opt, ce, 1.0, _unit(ce, "F_max")) == (0.0, 0.0)


# ---- numba ----------------------------------------------------------------------------------------
def _caller(inner, n_args):
    """A numba-compiled caller of ``inner`` (compiled with inline='always')."""
    names = [f"a{i}" for i in range(2 * n_args)]
    src = f"def caller({', '.join(names)}):\n    return inner({', '.join(names)})\n"
    ns = {"inner": inner}
    exec(src, ns)  # noqa: S102
    return numba.njit(ns["caller"])


def _distinct_laws():
    """The cases of LAW_CASES with distinct functions (the series share one SEE), and of the
    core only the laws the kernel binds."""
    seen, out = set(), []
    for c in LAW_CASES:
        role, _, lname, f = c.values
        if id(f) in seen or (role == "core" and lname not in elements.CORE_LAWS):
            continue
        seen.add(id(f))
        out.append(c)
    return out


@pytest.mark.parametrize("role,sub,lname,f", _distinct_laws())
def test_law_tangent_compiles_with_numba_and_agrees(role, sub, lname, f):
    """Compiled as the kernel compiles a law (jittable), standalone and inlined into a caller:
    the primal is bit for bit the compiled law's, the tangent the uncompiled tangent's."""
    params = _params(role, sub) if sub is not None else _params("series", get_registry().get(
        "series", "haeufle2014"))
    rng = np.random.default_rng(11)
    t = tangent(f)
    law_c = jittable(f, numba.njit, {})
    t_c = jittable(t, numba.njit, {})
    n_args = len(inspect.signature(f).parameters)
    t_inline = _caller(jittable(t, numba.njit(inline="always"), {}), n_args)
    for args in _points(role, sub, f, params, rng, n=12):
        dirs = tuple(_direction(a, rng) for a in args)
        out_py, d_py = t(*args, *dirs)
        for compiled in (t_c, t_inline):
            out_c, d_c = compiled(*args, *dirs)
            assert _flat(out_c) == _flat(law_c(*args))
            assert _flat(out_c) == _flat(out_py)
            assert _flat(d_c) == pytest.approx(_flat(d_py), rel=1e-13, abs=1e-300)


# ---- constructs, on small functions with hand-derived derivatives ----------------------------------
C_SCALE = 1.5
COEFFS = (1.0, -2.0, 0.5)
TABLE = np.array([0.0, 1.0, 4.0, 9.0, 16.0])
Rec = namedtuple("Rec", ["k", "m"])


def arith(x, y):
    return (x + y) * (x - y) / y ** 2 - x // 1.0 + x % 0.7 + -x + +y


def test_arithmetic():
    t = tangent(arith)
    x, y = 1.3, 0.8
    out, dx = t(x, y, 1.0, 0.0)
    assert out == arith(x, y)
    assert dx == pytest.approx(2 * x / y ** 2 + 1 - 1, rel=1e-14)
    _, dy = t(x, y, 0.0, 1.0)
    assert dy == pytest.approx(-2 * x ** 2 / y ** 3 + 1, rel=1e-14)


def powers(x, y):
    return x ** 3 + x ** y + 2.0 ** x + x ** -1 + x ** 0.5 + pow(x, 2)


def test_powers():
    t = tangent(powers)
    x, y = 1.7, 2.3
    out, dx = t(x, y, 1.0, 0.0)
    assert out == powers(x, y)
    assert dx == pytest.approx(3 * x ** 2 + y * x ** (y - 1) + math.log(2) * 2 ** x - x ** -2
                               + 0.5 * x ** -0.5 + 2 * x, rel=1e-13)
    _, dy = t(x, y, 0.0, 1.0)
    assert dy == pytest.approx(math.log(x) * x ** y, rel=1e-13)


def branches(x, p):
    """A docstring, a pass, a local reassigned in branches, several returns."""
    pass
    y = x
    if x > 1.0 and p.k > 0.0:
        y = x * p.k
    elif x > 0.0 or p.m < -10.0:
        y = x * x
    elif not x > -1.0:
        return -x, 0.0
    else:
        y = 2.0 * x
    return y, y * p.m


def test_if_elif_else_and_several_returns():
    t = tangent(branches)
    p, dp = Rec(3.0, 5.0), Rec(0.0, 0.0)
    assert t(2.0, p, 1.0, dp) == ((6.0, 30.0), (3.0, 15.0))
    assert t(0.5, p, 1.0, dp) == ((0.25, 1.25), (1.0, 5.0))
    assert t(-0.5, p, 1.0, dp) == ((-1.0, -5.0), (2.0, 10.0))
    assert t(-2.0, p, 1.0, dp) == ((2.0, 0.0), (-1.0, 0.0))
    assert t(2.0, p, 0.0, Rec(1.0, 1.0)) == ((6.0, 30.0), (2.0, 2.0 * 5.0 + 6.0))


def lazy(x):
    return math.log(x) if x > 0.0 else -x


def lazy_nested(x, y):
    z = (1.0 / x if x > 0.0 else 0.0) + (math.sqrt(y) if y >= 0.0 else y * y)
    return z


def guarded_division(x):
    return 1.0 / x if x != 0.0 else 0.0


def test_conditional_expressions_are_lazy():
    t = tangent(lazy)
    assert t(-1.0, 1.0) == (1.0, -1.0)  # log(-1) would raise
    assert t(2.0, 1.0) == (math.log(2.0), 0.5)
    t2 = tangent(lazy_nested)
    assert t2(0.0, -2.0, 1.0, 1.0) == (4.0, -4.0)  # 1/0 and sqrt(-2) are never evaluated
    out, d = t2(2.0, 4.0, 1.0, 1.0)
    assert out == 2.5 and d == pytest.approx(-0.25 + 0.25, abs=1e-16)


def test_the_generic_path_of_an_equality_guard_never_raises():
    """At x = 0 with a moving x the == rule follows the path of x != 0 (1/x): there it gives
    NaN, where the derivative does not exist, instead of raising ZeroDivisionError; the primal
    stays the law's."""
    t = tangent(guarded_division)
    out, d = t(0.0, 1.0)
    assert out == 0.0 and math.isnan(d)
    assert t(0.0, 0.0) == (0.0, 0.0)
    assert t(2.0, 1.0) == (0.5, -0.25)
    tc = jittable(t, numba.njit, {})
    out, d = tc(0.0, 1.0)
    assert out == 0.0 and math.isnan(d)


def for_loop(x, n):
    s = 0.0
    for i in range(n):
        s += COEFFS[i] * x ** i
    for c in COEFFS:
        s = s + c
    return s


def test_for_range_loop_and_constant_tuple():
    t = tangent(for_loop, inactive=("n",))
    x = 1.3
    out, d = t(x, 3, 1.0, 123.0)  # the tangent of an inactive argument is never read
    assert out == for_loop(x, 3)
    assert d == pytest.approx(COEFFS[1] + 2 * COEFFS[2] * x, rel=1e-14)
    assert tangent(for_loop)(x, 3, 1.0, 0.0) == (out, d)  # integer argument, zero tangent


def newton_sqrt(x):
    y = x
    while abs(y * y - x) > 1e-14 * x:
        y = 0.5 * (y + x / y)
    return y


def break_continue(x):
    s = 1.0
    for i in range(10):
        if i % 2 == 0:
            continue
        if i > 6:
            break
        s = s * x
    return s


def test_while_loop_break_continue():
    t = tangent(newton_sqrt)
    out, d = t(2.0, 1.0)
    assert out == newton_sqrt(2.0)
    assert d == pytest.approx(0.5 / math.sqrt(2.0), rel=1e-12)
    t = tangent(break_continue)
    assert t(1.5, 1.0) == (1.5 ** 3, pytest.approx(3 * 1.5 ** 2, rel=1e-15))


def augmented(x):
    y = x
    y *= x
    y += 1.0
    y /= 2.0
    y -= x
    y **= 2
    return y


def test_augmented_assignments():
    x = 1.7
    t = tangent(augmented)
    out, d = t(x, 1.0)
    inner = (x * x + 1.0) / 2.0 - x
    assert out == augmented(x)
    assert d == pytest.approx(2 * inner * (x - 1.0), rel=1e-14)


def tuples(x, i):
    a, b = x[0], x[1]
    c = (a * b, a + b)
    (u, v), w = c, x[2:]
    return c[1] * c[0], c[i], w + (a,), x[-1] - v * u


def test_tuples_packing_unpacking_subscripts():
    t = tangent(tuples)
    x, dx = (2.0, 3.0, 5.0), (1.0, 0.0, 0.0)
    out, d = t(x, 1, dx, 0.0)
    assert out == tuples(x, 1)
    # (a+b)ab, a+b, (x2, a), x2 - (a+b)ab  with a' = 1, b' = 0
    assert d == (2 * 2.0 * 3.0 + 3.0 ** 2, 1.0, (0.0, 1.0), -(2 * 2.0 * 3.0 + 3.0 ** 2))


def records(p, x):
    q = p
    return q.k * p.m * x, C_SCALE * p.k


def test_attributes_of_records_and_constants():
    t = tangent(records)
    out, d = t(Rec(2.0, 3.0), 4.0, Rec(1.0, 0.0), 0.0)
    assert out == (24.0, 3.0) and d == (12.0, C_SCALE)


def _sq_helper(x, scale=2.0):
    return scale * x * x


def _ipow(x, n):
    if n == 0:
        return 1.0
    return x * _ipow(x, n - 1)


@numba.njit
def _nb_helper(x):
    return math.exp(x)


def helpers(x, y):
    return _sq_helper(x) + _sq_helper(x, scale=y) + _ipow(x, 3) + _nb_helper(y) + \
        elements.power(x, 2.5)


def test_helpers_recursion_keywords_dispatchers_and_module_attributes():
    t = tangent(helpers)
    x, y = 1.2, 0.7
    out, dx = t(x, y, 1.0, 0.0)
    assert out == helpers(x, y)
    assert dx == pytest.approx(4 * x + 2 * y * x + 3 * x ** 2 + 2.5 * x ** 1.5, rel=1e-13)
    _, dy = t(x, y, 0.0, 1.0)
    assert dy == pytest.approx(x * x + math.exp(y), rel=1e-14)
    # the callees' tangents are bound in the tangent's globals and called by name
    g = t.__globals__
    assert any(getattr(v, "__musclebench_primal__", None) is _sq_helper for v in g.values())
    assert "_sq_helper_jvp(" in t.__musclebench_source__


def lookup(x):
    i = int(x * 4.0)
    frac = x * 4.0 - i
    return TABLE[i] + (TABLE[i + 1] - TABLE[i]) * frac


def test_lookup_table_with_computed_index():
    t = tangent(lookup)
    out, d = t(0.3, 1.0)
    assert out == lookup(0.3)
    assert d == pytest.approx((TABLE[2] - TABLE[1]) * 4.0, rel=1e-14)
    tc = jittable(t, numba.njit, {})
    assert tc(0.3, 1.0) == (out, d)


def builtins_(x, y):
    a = max(x, y, 0.5)
    b = min(x, y)
    c = abs(x - y)
    e = float(x) + int(x) + round(y)
    f = math.copysign(x, -1.0)
    g = x if math.isfinite(x) and not math.isnan(y) else 0.0
    return a, b, c, e, f, g


def test_min_max_abs_float_int_copysign_isfinite():
    t = tangent(builtins_)
    x, y = 1.6, 0.9
    out, dx = t(x, y, 1.0, 0.0)
    assert out == builtins_(x, y)
    assert dx == (1.0, 0.0, 1.0, 1.0, -1.0, 1.0)
    _, dy = t(x, y, 0.0, 1.0)
    assert dy == (0.0, 1.0, -1.0, 0.0, 0.0, 0.0)
    assert t(0.2, 0.1, 1.0, 1.0)[1][0] == 0.0  # max selects the constant 0.5
    assert t(-x, y, 1.0, 0.0)[1][4] == 1.0  # copysign(-1.6, -1) = -1.6: the sign is kept


def math_all(x):
    return (math.exp(x), math.expm1(x), math.log(x), math.log1p(x), math.log2(x),
            math.log10(x), math.sqrt(x), math.sin(x), math.cos(x), math.tan(x), math.asin(x),
            math.acos(x), math.atan(x), math.sinh(x), math.cosh(x), math.tanh(x),
            math.asinh(x), math.acosh(1.0 + x), math.atanh(x), math.erf(x), math.erfc(x),
            math.fabs(-x), math.atan2(x, 2.0), math.hypot(x, 2.0), math.log(x, 3.0),
            math.pow(x, 1.5), math.radians(x), math.degrees(x),
            np.exp(x), np.sqrt(x), np.tanh(x), np.arctan2(x, 2.0), np.square(x),
            np.maximum(x, 0.1), np.power(x, 3.0), np.abs(-x), np.log(x), np.cbrt(x))


def test_math_and_numpy_functions():
    x = 0.4
    s = 1 / math.sqrt(math.pi)
    expected = (math.exp(x), math.exp(x), 1 / x, 1 / (1 + x), 1 / (x * math.log(2)),
                1 / (x * math.log(10)), 0.5 / math.sqrt(x), math.cos(x), -math.sin(x),
                1 / math.cos(x) ** 2, 1 / math.sqrt(1 - x * x), -1 / math.sqrt(1 - x * x),
                1 / (1 + x * x), math.cosh(x), math.sinh(x), 1 / math.cosh(x) ** 2,
                1 / math.sqrt(x * x + 1), 1 / math.sqrt((1 + x) ** 2 - 1), 1 / (1 - x * x),
                2 * s * math.exp(-x * x), -2 * s * math.exp(-x * x), 1.0,
                2.0 / (x * x + 4.0), x / math.hypot(x, 2.0), 1 / (x * math.log(3.0)),
                1.5 * x ** 0.5, math.pi / 180, 180 / math.pi,
                math.exp(x), 0.5 / math.sqrt(x), 1 / math.cosh(x) ** 2, 2.0 / (x * x + 4.0),
                2 * x, 1.0, 3 * x * x, 1.0, 1 / x, 1 / (3 * x ** (2 / 3)))
    t = tangent(math_all)
    out, d = t(x, 1.0)
    assert out == math_all(x)
    assert len(d) == len(expected)
    for k, (got, want) in enumerate(zip(d, expected)):
        assert got == pytest.approx(want, rel=1e-13), k


def raises(x):
    if x < 0.0:
        raise ValueError(f"negative argument {x}")
    assert x < 100.0, "too large"
    return math.sqrt(x)


def test_raise_and_assert_stay():
    t = tangent(raises)
    with pytest.raises(ValueError, match="negative argument -1.0"):
        t(-1.0, 1.0)
    with pytest.raises(AssertionError, match="too large"):
        t(200.0, 1.0)
    assert t(4.0, 1.0) == (2.0, 0.25)


# ---- the == rule ------------------------------------------------------------------------------------
def fast_square(x, n):
    if n == 2.0:
        return x * x
    return x ** n


def fast_square_ne(x, n):
    if n != 2.0:
        return x ** n
    return x * x


def test_equality_branch_takes_the_generic_derivative_when_the_direction_leaves_it():
    for f in (fast_square, fast_square_ne):
        t = tangent(f)
        x = 1.3
        out, d_n = t(x, 2.0, 0.0, 1.0)
        assert out == x * x  # the law's own primal (its fast path), bit for bit
        assert d_n == pytest.approx(math.log(x) * x ** 2, rel=1e-14)
        assert t(x, 2.0, 1.0, 0.0) == (x * x, 2 * x)  # the direction keeps n = 2
        # the plain branch-taken rule when asked for
        tt = Differentiator(equality="taken").tangent(f)
        assert tt(x, 2.0, 0.0, 1.0) == (x * x, 0.0)


@pytest.mark.parametrize("custom", [False, True], ids=["generated", "hand-written"])
def test_power_fast_paths_have_the_exponent_derivative(custom):
    """``power``'s generated tangent (the == rule at its fast paths) and its hand-written one
    (CUSTOM_TANGENTS, used by default) against d(x^n) = n x^(n−1) dx + ln(x) x^n dn, and
    each other, also at x = 0."""
    t = Differentiator(custom=custom).tangent(elements.power)
    assert (t is autodiff._power_jvp) is custom
    for n in (1.5, 2.0, 2.5, 3.0, 4.0, 3.7, 1.0, 0.5):
        for x in (0.8, 1.9):
            out, d = t(x, n, 0.0, 1.0)
            assert out == elements.power(x, n)
            assert d == pytest.approx(math.log(x) * x ** n, rel=1e-12)
            out, d = t(x, n, 1.0, 0.0)
            assert d == pytest.approx(n * x ** (n - 1), rel=1e-12)
        assert t(0.0, n, 0.0, 0.0) == (0.0, 0.0)
        assert t(0.0, n, 0.0, 1.0) == (0.0, 0.0)  # 0^n = 0 near n > 0
        expected = 0.0 if n > 1 else (1.0 if n == 1 else math.inf)
        if custom or n not in (1.5, 2.5):  # generated: x * sqrt(x) at 0 is 0 * inf = NaN
            assert t(0.0, n, 1.0, 0.0) == (0.0, expected)
        else:
            assert math.isnan(t(0.0, n, 1.0, 0.0)[1])
    generated = Differentiator(custom=False).tangent(elements.power)
    rng = np.random.default_rng(2)
    for _ in range(50):
        args = (rng.uniform(0, 2), float(rng.choice([1.5, 2.0, 2.5, 3.0, 4.0, 2.7])),
                rng.uniform(-1, 1), float(rng.choice([0.0, rng.uniform(-1, 1)])))
        a, b = autodiff._power_jvp(*args), generated(*args)
        assert a[0] == b[0] and a[1] == pytest.approx(b[1], rel=1e-14)


# ---- numerical safety ---------------------------------------------------------------------------------
def pow_const(x):
    return x ** 0.5, x ** 2.5, x ** 3, x ** 1


def pow_var(x, y):
    return x ** y


def roots(x):
    return math.sqrt(x), abs(x), max(x, 0.0), min(0.0, x), math.log(x) if x > 0 else 0.0


def test_numerically_safe_derivatives():
    t = tangent(pow_const)
    assert t(0.0, 0.0) == ((0.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 0.0))
    out, d = t(0.0, 1.0)
    assert d == (math.inf, 0.0, 0.0, 1.0)  # d/dx √x at 0+ is infinite, never NaN
    t = tangent(pow_var)
    assert t(-2.0, 2.0, 1.0, 0.0) == (4.0, -4.0)  # no log(-2) for a constant exponent
    assert t(0.0, 2.0, 1.0, 0.0) == (0.0, 0.0)
    assert t(0.0, 2.0, 1.0, 1.0) == (0.0, 0.0)  # 0^y = 0 near y = 2
    out, d = t(-2.0, 2.0, 0.0, 1.0)  # (-2)^y is undefined off integers: NaN, no exception
    assert out == 4.0 and math.isnan(d)
    t = tangent(roots)
    out, d = t(0.0, 0.0)
    assert d == (0.0, 0.0, 0.0, 0.0, 0.0)
    out, d = t(0.0, 1.0)
    assert d == (math.inf, 1.0, 1.0, 0.0, 0.0)  # abs at 0: +u'; min/max ties: first argument
    tc = jittable(tangent(roots), numba.njit, {})
    assert tc(0.0, 0.0) == ((0.0, 0.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 0.0, 0.0))


# ---- unsupported constructs -----------------------------------------------------------------------------
OPTIONS = {"a": 1.0}


def uses_unknown(x):
    return math.gamma(x)  # <- here


def uses_try(x):
    try:  # <- here
        return 1.0 / x
    except ZeroDivisionError:
        return 0.0


def uses_with(x):
    with open("f"):  # <- here
        return x


def uses_lambda(x):
    g = lambda u: u * u  # noqa: E731  # <- here
    return g(x)


def uses_list(x):
    y = [x, x]  # <- here
    return y[0]


def uses_dict(x):
    return {"a": x}["a"]  # <- here


def uses_set(x):
    return len({x})  # <- here


def uses_comprehension(x):
    return sum(v for v in (x, x))  # <- here


def uses_string(x):
    label = "a" + "b"  # <- here
    return x, label


def uses_global(x):
    global C_SCALE  # <- here
    return x * C_SCALE


def uses_dict_attribute(x):
    return OPTIONS.get("a") * x  # <- here


def uses_method(x):
    return x.conjugate()  # <- here


def uses_generator(x):
    yield x  # <- here


def uses_closure_factory():
    k = 2.0

    def inner(x):
        return k * x  # <- here
    return inner


def uses_bad_helper(x):
    return uses_unknown(x) + 1.0  # <- here


def uses_item_assignment(x):
    y = np.zeros(2)
    y[0] = x  # <- here
    return y[0]


UNSUPPORTED = [
    (uses_unknown, "math.gamma"), (uses_try, "try"), (uses_with, "with"),
    (uses_lambda, "lambda"), (uses_list, "a list"), (uses_dict, "a dict"), (uses_set, "a set"),
    (uses_comprehension, "generator expression"), (uses_string, "string"),
    (uses_global, "global"), (uses_dict_attribute, "dict, not a module or a parameter record"),
    (uses_method, "method call"), (uses_generator, "yield"),
    (uses_closure_factory(), "closure"), (uses_item_assignment, "item or attribute"),
]


def _marked_line(f) -> int:
    lines, start = inspect.getsourcelines(f)
    return start + next(i for i, ln in enumerate(lines) if "# <- here" in ln)


@pytest.mark.parametrize("f,construct", UNSUPPORTED, ids=[f.__name__ for f, _ in UNSUPPORTED])
def test_unsupported_construct_names_function_line_and_construct(f, construct):
    with pytest.raises(NotDifferentiable) as info:
        tangent(f)
    exc = info.value
    msg = str(exc)
    assert f"{f.__module__}.{f.__qualname__}" in msg
    assert exc.lineno == _marked_line(f)
    assert f"line {exc.lineno}" in msg and "<- here" in msg and construct in msg
    assert exc.filename == __file__


def test_an_undifferentiable_helper_is_named_with_its_caller():
    with pytest.raises(NotDifferentiable) as info:
        tangent(uses_bad_helper)
    msg = str(info.value)
    assert info.value.function.endswith("uses_unknown")
    assert msg.startswith(f"{__name__}.uses_bad_helper (line {_marked_line(uses_bad_helper)})"
                          ", which calls ")
    assert "math.gamma" in msg


def test_a_law_without_source_or_a_lambda_law():
    ns: dict = {}
    exec("def nosource(x):\n    return 2.0 * x\n", ns)  # noqa: S102
    with pytest.raises(NotDifferentiable, match="nosource .*source is unavailable"):
        tangent(ns["nosource"])
    law = staticmethod(lambda x: x * x).__func__  # noqa: E731
    with pytest.raises(NotDifferentiable, match="lambda"):
        tangent(law)
    with pytest.raises(NotDifferentiable, match="not a Python function"):
        tangent(math.exp)


# ---- the kernel compiler's use: template functions calling laws by bound names ---------------------
def template_balance(l, lmtc, ce, ps):
    """A template function: calls laws by the names the kernel binds."""
    return see_force(lmtc - l, ps) - f_pee(l, ce) + template_helper(l, ce)  # noqa: F821


def template_helper(l, ce):
    return HAS_DAMPING * ce.F_max * l  # noqa: F821


def test_namespace_template_functions_and_laws_bound_by_name():
    series = get_registry().get("series", "haeufle2014")
    params = _params("series", series)
    ce, ps = record(params.ce), record(params.series)
    ns = {"see_force": laws_of(series)["see_force"], "f_pee": elements.f_pee,
          "template_helper": template_helper, "HAS_DAMPING": True, "math": math}
    d = Differentiator(ns)
    t = d.tangent(template_balance)
    assert ns[jvp_name("template_balance")] is t and t.__globals__ is ns
    assert {"see_force_jvp", "f_pee_jvp", "template_helper_jvp"} <= set(d.bound)
    assert ns["see_force_jvp"].__musclebench_primal__ is laws_of(series)["see_force"]

    def primal(l, lmtc, ce, ps):
        return ns["see_force"](lmtc - l, ps) - elements.f_pee(l, ce) + ce.F_max * l

    rng = np.random.default_rng(3)
    for l in (0.010, 0.0145, 0.017):
        args = (l, 0.0615, ce, ps)
        dirs = tuple(_direction(a, rng) for a in args)
        out, _ = assert_matches_fd(primal, t, args, dirs)
        assert out == primal(*args)


# ---- hooks for the kernel compiler ----------------------------------------------------------------------
def test_generated_source_is_inspectable_and_fingerprinted():
    t = tangent(elements.f_isom)
    assert inspect.getsource(t) == t.__musclebench_source__
    assert fingerprint(t) != fingerprint(elements.f_isom)
    import hashlib

    digest = hashlib.sha256(Path(autodiff.__file__).read_bytes()).hexdigest()[:16]
    assert autodiff.GENERATOR_VERSION.endswith(digest)


# ---- more constructs and the API edges --------------------------------------------------------------
ORIGIN = Rec(0.5, -1.0)


def _interp(x, xs, ys):
    for i in range(len(xs) - 1):
        if x < xs[i + 1]:
            return ys[i] + (ys[i + 1] - ys[i]) * (x - xs[i]) / (xs[i + 1] - xs[i])
    return ys[len(ys) - 1]


XS = np.array([0.0, 1.0, 2.0, 3.0])
YS = np.array([0.0, 2.0, 3.0, 7.0])


def table_to_helper(x):
    """A lookup table passed to a helper, a named-tuple constant, annotated and multiple
    assignment."""
    a = b = x * ORIGIN.k
    c: float = a + b + ORIGIN.m
    return _interp(x, XS, YS) + c


def test_tables_passed_to_helpers_named_tuple_constants_multiple_assignment():
    t = tangent(table_to_helper)
    out, d = t(1.5, 1.0)
    assert out == table_to_helper(1.5)
    assert d == pytest.approx(1.0 + 2 * ORIGIN.k, rel=1e-14)
    tc = jittable(t, numba.njit, {})
    assert tc(2.5, 1.0) == t(2.5, 1.0) == (pytest.approx(5.0 + 2.5 - 1.0), 4.0 + 1.0)


def reassigns_inactive(x, s):
    s = s * x
    return s


def test_an_inactive_parameter_reassigned_a_differentiated_value_starts_from_zero():
    t = tangent(reassigns_inactive, inactive=("s",))
    assert t(2.0, 3.0, 1.0, 99.0) == (6.0, 3.0)  # s_d = 99 is never read
    assert tangent(reassigns_inactive)(2.0, 3.0, 1.0, 1.0) == (6.0, 5.0)


def for_enumerate(x):
    s = 0.0
    for i in enumerate((x, x)):  # <- here
        s += x
    return s


def in_test(x):
    if x in (1.0, 2.0):  # <- here
        return 0.0
    return x


def min_of_tuple(x):
    return min(x)  # <- here


def bool_value(x, y):
    return x or y  # <- here


def bad_keyword(x):
    return _sq_helper(x, size=2.0)  # <- here


@pytest.mark.parametrize("f,construct", [(in_test, "'in' test"), (min_of_tuple, "tuple"),
                                         (bool_value, "and/or"), (bad_keyword, "'size'"),
                                         (for_enumerate, "for loop over anything but")])
def test_more_unsupported(f, construct):
    with pytest.raises(NotDifferentiable) as info:
        tangent(f)
    assert info.value.lineno == _marked_line(f) and construct in str(info.value)


def even_odd(x, n):
    if n <= 0:
        return x
    return template_odd(2.0 * x, n - 1)  # noqa: F821


def odd_even(x, n):
    if n <= 0:
        return -x
    return template_even(x * x, n - 1)  # noqa: F821


def test_bind_and_mutual_recursion_in_a_namespace():
    """Two template functions calling each other by their bound names; bind() generates the
    tangent of a name bound in the namespace."""
    import types

    ns: dict = {}
    ns["template_even"] = types.FunctionType(even_odd.__code__, ns, "even_odd")
    ns["template_odd"] = types.FunctionType(odd_even.__code__, ns, "odd_even")
    d = Differentiator(ns)
    t = d.bind("template_even")
    assert ns["template_even_jvp"] is t and "template_odd_jvp" in ns
    # even(x, 2) = odd(2x, 1) = even(4x², 0) = 4x²
    out, dx = t(1.5, 2, 1.0, 0.0)
    assert out == 4 * 1.5 ** 2 and dx == pytest.approx(8 * 1.5, rel=1e-15)
    # a law bound under a kernel name: standalone in its own module, bound by the name rule
    ns2 = {"f_isom": elements.f_isom}
    t2 = Differentiator(ns2).bind("f_isom")
    assert ns2["f_isom_jvp"] is t2 and t2.__globals__ is not ns2
    with pytest.raises(KeyError):
        Differentiator(ns2).bind("nothing")
    with pytest.raises(ValueError):
        Differentiator().bind("f_isom")


def test_a_bad_equality_mode_is_refused():
    with pytest.raises(ValueError, match="equality"):
        Differentiator(equality="sometimes")


def test_primal_subexpressions_are_computed_once():
    """Three-address form: the tangent code calls each primal function (exp, tanh, the helpers)
    as often as the law does, and every rule reuses the primal result (exp' = exp, tanh' =
    1 − tanh²)."""
    reg = get_registry()
    tanh_law = laws_of(_example("musclebench_tanh_eccentric").TanhEccentric())["force"]
    for f, name, called in (
            (laws_of(reg.get("eccentric", "exponential"))["force"], "math.exp(", "math.exp("),
            (tanh_law, "math.tanh(", "math.tanh("), (elements.f_isom, "math.exp(", "math.exp("),
            (elements.f_isom, "power(", "power_jvp(")):
        law_src = inspect.getsource(f)
        jvp_src = tangent(f).__musclebench_source__
        assert jvp_src.count(called) == law_src.count(name) > 0, (f, name)


# ---- vector (multi-lane) tangents ---------------------------------------------------------------
def _kind(name, value):
    """The vector-tangent kind of an argument: records, tuples, floats; ints and sigma
    inactive."""
    if name == "sigma" or isinstance(value, (bool, int, np.integer)):
        return None
    if isinstance(value, tuple) and hasattr(value, "_fields"):
        return autodiff.record_kind(value._fields)
    if isinstance(value, tuple):
        return ("tuple", tuple(_kind(name, v) for v in value))
    return "float"


def _lay_out(kind, row):
    """(rows structure the vector tangent takes, next free row) for an argument of ``kind``."""
    if kind is None:
        return 0, row
    if kind == "float":
        return row, row + 1
    if kind[0] == "record":
        return row, row + len(kind[1])
    rows = []
    for k in kind[1]:
        r, row = _lay_out(k, row)
        rows.append(r)
    return tuple(rows), row


def _lane(value, kind, rows, W, ldw, c):
    """Lane c of an argument's tangent, as the scalar tangent takes it."""
    if kind is None:
        return 0.0 if not isinstance(value, tuple) else value
    if kind == "float":
        return float(W[rows * ldw + c])
    if kind[0] == "record":
        return type(value)(*[float(W[(rows + i) * ldw + c]) for i in range(len(kind[1]))])
    return tuple(_lane(v, k, r, W, ldw, c) for v, k, r in zip(value, kind[1], rows))


def vector_run(f, args, kinds=None, nl=6, lanes=None, seed=0, fn=None, vt=None):
    """Run the vector tangent of ``f`` at ``args`` with ``nl`` lanes: random tangents, lane 0
    all zero, ``lanes`` {lane: {argument index: tangent}} overriding; NaN in every row the
    tangent must write. Returns (result, vector tangent, workspace, rows, output rows)."""
    names = list(inspect.signature(f).parameters)
    kinds = kinds if kinds is not None else [_kind(n, a) for n, a in zip(names, args)]
    vt = vt if vt is not None else autodiff.vector_tangent(f, kinds)
    rows, r = [], 1
    for k in kinds:
        x, r = _lay_out(k, r)
        rows.append(x)
    n_in = r
    outs = list(range(r, r + vt.n_out))
    tmp = r + vt.n_out
    ldw = nl + 3  # lanes beyond nl must stay untouched
    W = np.zeros((tmp + vt.tmp_rows + 2) * ldw)
    rng = np.random.default_rng(seed)
    W[ldw:n_in * ldw] = rng.uniform(-1.0, 1.0, (n_in - 1) * ldw)
    W[ldw:n_in * ldw:ldw] = 0.0
    for c, given in (lanes or {}).items():
        for i, value in given.items():
            for row, v in zip(np.atleast_1d(rows[i]).ravel(), np.atleast_1d(value).ravel()):
                W[row * ldw + c] = v
    W[n_in * ldw:] = np.nan
    untouched = W.reshape(-1, ldw)[:, nl:].copy()
    out = (fn or vt.function)(*args, *rows, W, ldw, nl, tmp, *outs)
    assert np.array_equal(W.reshape(-1, ldw)[:, nl:], untouched, equal_nan=True)
    return out, vt, W, rows, outs, kinds, ldw


def assert_lanes_match_scalar(f, args, kinds=None, nl=6, lanes=None, seed=0, fn=None, vt=None,
                              scalar=None, rtol=1e-12):
    """Every lane of the vector tangent against the scalar tangent along that lane's
    direction (NaN where it gives NaN), and the primal bit for bit the function's."""
    out, vt, W, rows, outs, kinds, ldw = vector_run(f, args, kinds, nl, lanes, seed, fn, vt)
    want = f(*args)
    assert _flat(out) == _flat(want) and type(out) is type(want)
    names = list(inspect.signature(f).parameters)
    t = scalar or tangent(f, inactive=[n for n, k in zip(names, kinds) if k is None])
    got = np.array([[W[o * ldw + c] for c in range(nl)] for o in outs])
    ref = []
    for c in range(nl):
        dirs = [_lane(a, k, r, W, ldw, c) for a, k, r in zip(args, kinds, rows)]
        o, d = t(*args, *dirs)
        ref.append(_flat(d))
    ref = np.array(ref, dtype=float).T
    assert got.shape == ref.shape
    scale = np.nanmax(np.abs(np.where(np.isfinite(ref), ref, 0.0)), axis=1, keepdims=True)
    both_nan = np.isnan(got) & np.isnan(ref)
    with np.errstate(invalid="ignore"):
        ok = both_nan | (got == ref) | (np.abs(got - ref) <= rtol * scale)
    assert ok.all(), (f.__qualname__, got, ref)
    return got, ref


VECTOR_CASES = [
    (arith, (1.3, 0.8)), (powers, (1.7, 2.3)), (branches, (2.0, Rec(3.0, 5.0))),
    (branches, (0.5, Rec(3.0, 5.0))), (branches, (-0.5, Rec(3.0, 5.0))),
    (branches, (-2.0, Rec(3.0, 5.0))), (lazy, (-1.0,)), (lazy, (2.0,)),
    (lazy_nested, (0.0, -2.0)), (lazy_nested, (2.0, 4.0)), (guarded_division, (0.0,)),
    (guarded_division, (2.0,)), (for_loop, (1.3, 3)), (newton_sqrt, (2.0,)),
    (break_continue, (1.5,)), (augmented, (1.7,)), (tuples, ((2.0, 3.0, 5.0), 1)),
    (records, (Rec(2.0, 3.0), 4.0)), (lookup, (0.3,)), (builtins_, (1.6, 0.9)),
    (builtins_, (0.2, 0.1)), (builtins_, (0.9, 0.9)), (math_all, (0.4,)), (raises, (4.0,)),
    (fast_square, (1.3, 2.0)), (fast_square_ne, (1.3, 2.0)), (fast_square, (1.3, 2.5)),
    (pow_const, (0.0,)), (pow_const, (0.7,)), (pow_var, (-2.0, 2.0)), (pow_var, (0.0, 2.0)),
    (pow_var, (1.5, 2.0)), (roots, (0.0,)), (roots, (0.3,)), (table_to_helper, (1.5,)),
    (reassigns_inactive, (2.0, 3.0)),
]


@pytest.mark.parametrize("f,args", VECTOR_CASES,
                         ids=[f"{f.__name__}{args}" for f, args in VECTOR_CASES])
def test_vector_tangent_lanes_match_the_scalar_tangent(f, args):
    """Every construct of the scalar generator, uncompiled: each lane equals the scalar
    tangent along its direction (lane 0 a zero direction: no NaN from a safe rule there),
    the primal is bit for bit the function's, and lanes past ``nl`` are never touched."""
    assert_lanes_match_scalar(f, args)


def swap(x, y):
    a, b = x * 2.0, y * 3.0
    for _ in range(3):
        a, b = b, a
    return a - b


def loop_carried(x, n):
    s = x
    t = 0.0
    for i in range(n):
        t = s
        s = s * x + t
    return s, t


def test_vector_tangent_swaps_and_loop_carried_variables():
    """Values read before they are overwritten (a, b = b, a), a variable assigned zero then
    differentiated values in a loop, one read before its reassignment."""
    assert_lanes_match_scalar(swap, (1.2, 0.7))
    assert_lanes_match_scalar(loop_carried, (1.1, 4))


@pytest.mark.parametrize("f,args", [(fast_square, (1.3, 2.0)), (fast_square_ne, (1.3, 2.0)),
                                    (guarded_division, (0.0,))])
def test_vector_tangent_equality_rule_lane_by_lane(f, args):
    """The == rule per lane: lanes that keep the equality take the branch taken, lanes that
    leave it the generic path; all keep, all leave and mixed (recomputed lane by lane)."""
    n = len(args)
    last = n - 1  # the exponent (or x of the guarded division) moves in the "leave" lanes
    keep = {c: {last: 0.0} for c in range(4)}
    leave = {c: {last: 1.0 + c} for c in range(4)}
    mixed = {0: {last: 0.0}, 1: {last: 1.0}, 2: {last: 0.0}, 3: {last: -2.0}}
    for lanes in (keep, leave, mixed):
        got, ref = assert_lanes_match_scalar(f, args, nl=4, lanes=lanes)
    vt = autodiff.vector_tangent(f, [_kind("", a) for a in args])
    assert "for _ad_c in range(_ad_nl):" in vt.source  # the lane-by-lane rerun exists


def test_vector_tangent_hand_values():
    """Closed forms: d(x³ + xʸ)/dx, /dy in two lanes, at once."""
    x, y = 1.7, 2.3

    def f(x, y):
        return x ** 3 + x ** y

    out, vt, W, rows, outs, kinds, ldw = vector_run(
        f, (x, y), nl=2, lanes={0: {0: 1.0, 1: 0.0}, 1: {0: 0.0, 1: 1.0}})
    assert out == f(x, y)
    assert W[outs[0] * ldw] == pytest.approx(3 * x ** 2 + y * x ** (y - 1), rel=1e-14)
    assert W[outs[0] * ldw + 1] == pytest.approx(math.log(x) * x ** y, rel=1e-14)


@pytest.mark.parametrize("role,sub,lname,f", LAW_CASES)
def test_vector_tangent_of_every_law_matches_its_scalar_tangent(role, sub, lname, f):
    """Every law of the built-ins, the example plugins and the core, at points spanning its
    branches: lanes against the scalar tangent, primal bit for bit."""
    params = _params(role, sub) if sub is not None else _params("series", get_registry().get(
        "series", "haeufle2014"))
    rng = np.random.default_rng(zlib.crc32(f"v:{role}:{getattr(sub, 'name', '')}.{lname}"
                                           .encode()))
    names = list(inspect.signature(f).parameters)
    pts = _points(role, sub, f, params, rng, n=8)
    vt = autodiff.vector_tangent(f, [_kind(n, a) for n, a in zip(names, pts[0])])
    for i, args in enumerate(pts):
        assert_lanes_match_scalar(f, args, vt=vt, seed=i)


@pytest.mark.parametrize("f,args,lanes", [
    (tuples, ((2.0, 3.0, 5.0), 1), None), (lookup, (0.3,), None), (swap, (1.2, 0.7), None),
    (loop_carried, (1.1, 4), None), (roots, (0.0,), None),
    (fast_square, (1.3, 2.0), {0: {1: 0.0}, 1: {1: 1.0}, 2: {1: 0.0}})],
    ids=["tuples", "lookup", "swap", "loop_carried", "roots", "fast_square-mixed"])
def test_vector_tangent_compiles_with_numba_and_agrees(f, args, lanes):
    """Compiled by numba as the kernel compiles a law (jittable): the same lanes as uncompiled
    (tuples indexed at run time, lookup tables, loops, safe rules, the == rule recomputing
    mixed lanes one by one), the primal bit for bit. The laws' vector tangents are compiled
    and checked in their wrappers (tests/test_sensitivities.py)."""
    names = list(inspect.signature(f).parameters)
    vt = autodiff.vector_tangent(f, [_kind(n, a) for n, a in zip(names, args)])
    compiled = jittable(vt.function, numba.njit, {})
    out_c, _, W_c, *_ = vector_run(f, args, nl=3, lanes=lanes, vt=vt, fn=compiled)
    out_p, _, W_p, *_ = vector_run(f, args, nl=3, lanes=lanes, vt=vt)
    assert _flat(out_c) == _flat(jittable(f, numba.njit, {})(*args)) == _flat(out_p)
    assert W_c == pytest.approx(W_p, rel=1e-13, abs=1e-300, nan_ok=True)


def test_vector_tangent_of_template_hyperbola_root_and_force():
    """The kernel template's closed-form CE velocity (template.hyperbola_root: its dmax == 0
    test compares differentiated values, the == rule) and the hyperbola force, damped and
    undamped, lanes keeping and leaving dmax = 0, against the scalar tangent and central
    differences."""
    from musclebench.kernel import template

    root, force = template.hyperbola_root, template.hyperbola_force
    kinds = ["float", "float", None] + ["float"] * 7
    rng = np.random.default_rng(9)
    for dmax in (60.0, 0.0):
        args = (0.08, 0.9, -1.0, 0.5, 10.0, 2.0, 30.0, 0.015, dmax, 0.01)
        lanes = {1: {8: 0.0}, 2: {8: 1.0}, 3: {8: 0.0}}  # dmax kept / moved
        got, ref = assert_lanes_match_scalar(root, args, kinds=kinds, nl=4, lanes=lanes)
        out, vt, W, rows, outs, _, ldw = vector_run(root, args, kinds=kinds, nl=4, lanes=lanes)
        assert out == root.py_func(*args) and out[1] is True
        for c in range(1, 4):
            dirs = tuple(0.0 if k is None else W[r * ldw + c] for k, r in zip(kinds, rows))

            def v(*a):
                return root.py_func(*a)[0]

            fd = central_difference(v, args, dirs)[0]
            assert abs(W[outs[0] * ldw + c] - fd) <= 1e-6 * abs(fd), (dmax, c)
    fargs = (-0.02, 0.5, 0.3, 0.9, 1000.0, 0.015)
    assert_lanes_match_scalar(force, fargs, kinds=["float"] * 6)


def recursive(x, n):
    return _ipow(x, n)


def test_vector_tangent_refuses_recursion_and_unknown_structures():
    """A recursive helper (the workspace could not be bounded) and a tuple slice with computed
    bounds: NotDifferentiable, naming the function."""
    with pytest.raises(NotDifferentiable, match=r"_ipow.*recursion"):
        autodiff.vector_tangent(recursive, ["float", None])

    def computed_slice(x, i):
        return x[i:][0]

    with pytest.raises(NotDifferentiable, match="computed bounds"):
        autodiff.vector_tangent(computed_slice, [autodiff.tuple_kind(3), None])
    with pytest.raises(NotDifferentiable, match="gamma"):
        autodiff.vector_tangent(uses_unknown, ["float"])
    with pytest.raises(ValueError, match="kind"):
        autodiff.vector_tangent(arith, ["float", "text"])


def test_vector_tangent_preaccumulates_a_chain_into_one_loop():
    """Lean code: f_isom (a chain of seven operations on the length and four parameters) writes
    one row per call, its result, in one loop over the lanes (the partials multiplied in
    scalars before it); an inactive argument costs nothing."""
    ce_kind = autodiff.record_kind(elements.CEParameters.model_fields)
    vt = autodiff.vector_tangent(elements.f_isom, ["float", ce_kind], out="float")
    body = vt.source.split("def vt_f_isom_lanes")[0]
    assert body.count("for _ad_c in range(") == 2  # one per branch (the two limbs)
    assert vt.tmp_rows == 0
    vt2 = autodiff.vector_tangent(elements.f_isom, [None, ce_kind], out="float")
    assert "l_ce_r *" not in vt2.source  # no tangent of the inactive length is read
