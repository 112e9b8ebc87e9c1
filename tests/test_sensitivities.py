"""The kernel's forward sensitivities: the tangent wrappers of the laws and the derivatives of
F_MTC they give.

Independent expectations only: the scalar tangents of :func:`musclebench.kernel.autodiff.tangent`
(the wrappers' lanes must equal them along each lane's direction) and central differences of
each law (the central-difference wrappers, ``tangents="fd"``); for whole ICEs, central
differences of ICEs run with perturbed parameters and switching times (Richardson-extrapolated,
the ICEs at rtol 1e-12) at 20+ states (lengths x parameter points) per combination.
"""
from __future__ import annotations

import ctypes
import dataclasses
import inspect
import math
import warnings
import zlib

import numpy as np
import pytest

import musclebench as mb
from musclebench.kernel import abi, autodiff, status
from musclebench.kernel import submodel as sm
from musclebench.kernel import cache
from musclebench.kernel.compose import TangentWarning, kernel_for
from musclebench.kernel.template import workspace_rows
from musclebench.model.combination import Combination
from musclebench.registry import get_registry

from test_autodiff import _example, _flat, _params, _points, record

EYRING = "musclebench_eyring_series"


def _eyring():
    return _example(EYRING).EyringSeries()


def _submodels():
    """Every built-in sub-model, the three example plugins' and the core laws."""
    reg = get_registry()
    out = [sub for role in ("activation", "eccentric", "series")
           for _, sub in sorted(reg.submodels[role].items())
           if type(sub).__module__.startswith("musclebench_plugins.")]
    out += [_example("musclebench_asymmetric_activation").AsymmetricActivation(),
            _example("musclebench_tanh_eccentric").TanhEccentric(), _eyring(), sm.CORE]
    return out


SUBMODELS = _submodels()
SUB_IDS = [f"{s.role}:{s.name}" for s in SUBMODELS]


# ---- one wrapper at a time ----------------------------------------------------------------------
_F = ctypes.c_double
_PTR = ctypes.POINTER(ctypes.c_double)


def _call(fn, compiled, values):
    """Call a wrapper with ``values`` (floats, float arrays for pointers, an int64 array for R),
    through its C signature when compiled."""
    if not compiled:
        return int(fn(*values))
    args = []
    for v in values:
        if isinstance(v, np.ndarray) and v.dtype == np.int64:
            args.append(v.ctypes.data_as(ctypes.POINTER(ctypes.c_int64)))
        elif isinstance(v, np.ndarray):
            args.append(v.ctypes.data_as(_PTR))
        else:
            args.append(v)
    return int(fn.ctypes(*args))


def _points_for(sub, slot, law, rng, n=6):
    """Argument tuples of ``law`` (as test_autodiff builds them) spanning its branches."""
    role = "core" if sub is sm.CORE else sub.role
    params = _params(role, sub) if role != "core" else _params(
        "series", get_registry().get("series", "haeufle2014"))
    return _points(role, None if role == "core" else sub, law, params, rng, n=n), params


def _layout_rows(slot, n_state, n_p, tmp_rows):
    """R for a tangent slot: its arguments' rows, out and tmp, one block after another."""
    names = abi.TANGENT_ROWS[slot]
    size = {"x": max(n_state, 1), "ce": len(abi.CE_FIELDS), "p": n_p,
            "out": max(n_state, 2), "tmp": tmp_rows + 1}
    R = np.zeros(len(names), dtype=np.int64)
    r = 1
    for k, a in enumerate(names):
        R[k] = r
        r += size.get(a, 1)
    return R, r


def _wrapper_values(slot, args, W, ldw, nl, R, o):
    """The wrapper's arguments for the law's arguments ``args`` (records and states as
    arrays)."""
    values = []
    for a, v in zip(sm._law_args(slot), args):
        if a in ("ce", "p"):
            values.append(np.array([float(x) for x in v] or [0.0]))
        elif a == "x":
            values.append(np.array(v, dtype=float))
        else:
            values.append(float(v))
    return values + [o, W, ldw, nl, R]


def _directions(slot, args, W, ldw, c, R):
    """Lane c of each argument's rows, as the scalar tangent takes them."""
    out = []
    names = abi.TANGENT_ROWS[slot]
    for a, v in zip(sm._law_args(slot), args):
        r = int(R[names.index(a)])
        if a == "sigma":
            out.append(0.0)
        elif a == "x":
            out.append(tuple(float(W[(r + i) * ldw + c]) for i in range(len(v))))
        elif a in ("ce", "p"):
            out.append(type(v)(*[float(W[(r + i) * ldw + c]) for i in range(len(v))]))
        else:
            out.append(float(W[r * ldw + c]))
    return out


def _lanes(slot, args, R, rows, ldw, nl, rng):
    """A workspace with the arguments' tangents: lane 0 zero, lanes 1..nl/2 one input each
    (as the kernel seeds a parameter), the others every input at once; each tangent in
    proportion to its input's magnitude (central differences take one step per lane). The
    rows from ``out`` on are NaN."""
    names = abi.TANGENT_ROWS[slot]
    W = np.zeros(rows * ldw)
    inputs = []  # (row, value)
    for a, v in zip(sm._law_args(slot), args):
        if a == "sigma":
            continue
        r = int(R[names.index(a)])
        values = list(v) if a in ("x", "ce", "p") else [v]
        inputs += [(r + i, float(x)) for i, x in enumerate(values)]
    for c in range(1, nl):
        chosen = [inputs[(c - 1) % len(inputs)]] if c <= nl // 2 else inputs
        for row, value in chosen:
            W[row * ldw + c] = rng.uniform(-1.0, 1.0) * (abs(value) if value else 1.0)
    W[R[names.index("out")] * ldw:] = np.nan
    return W


@pytest.fixture(scope="module", params=SUBMODELS, ids=SUB_IDS)
def wrappers(request):
    sub = request.param
    return (sub, sm.wrappers_for(sub, True, cache.writable_dir("kernels"), print),
            sm.wrappers_for(sub, False),
            sm.wrappers_for(sub, True, cache.writable_dir("kernels"), print, tangents="fd"))


def test_tangent_wrappers_against_scalar_tangents_and_central_differences(wrappers):
    """Every tangent wrapper of every built-in, example and core law, compiled and uncompiled,
    at points spanning the law's branches with 14 random lanes (the first zero): the primal
    written through ``o`` bit for bit the law's (and the primal wrapper's), each lane the scalar
    tangent's along its direction (1e-12 of the output's scale), the central-difference wrapper
    within its accuracy (1e-4 of the scale, 1e-6 typically; less far down a steep tail), compiled and uncompiled the same, and no row written but the
    outputs and the law's own."""
    sub, comp, py, fd = wrappers
    assert not comp.tangent_fallbacks and not py.tangent_fallbacks  # all differentiated
    n_state = comp.n_state
    n_p = max(1, len(sub.Parameters.model_fields))
    nl, ldw = 14, 16
    checked = 0
    for slot in sm.slots_of(sub.role):
        if slot not in abi.TANGENT_ROWS or (slot not in comp.declared and sub is not sm.CORE):
            continue
        law = comp.laws[slot]
        scalar = autodiff.tangent(law, inactive=[
            n for n, a in zip(inspect.signature(law).parameters, sm._law_args(slot))
            if a == "sigma"])
        rng = np.random.default_rng(zlib.crc32(f"{sub.name}:{slot}".encode()))
        pts, _ = _points_for(sub, slot, law, rng)
        R, rows = _layout_rows(slot, n_state, n_p, comp.tmp_rows)
        i_out, i_tmp = abi.TANGENT_ROWS[slot].index("out"), abi.TANGENT_ROWS[slot].index("tmp")
        n_out = n_state if abi.LAW_ABI[slot][3] == "state" else abi.LAW_ABI[slot][3]
        for args in pts:
            W0 = _lanes(slot, args, R, rows, ldw, nl, rng)
            want = law(*args)
            results = {}
            for name, w, compiled in (("compiled", comp, True), ("python", py, False),
                                      ("fd", fd, True)):
                W = W0.copy()
                o = np.full(max(n_out, 1), np.nan)
                assert _call(w.functions[f"{slot}_vt"], compiled,
                             _wrapper_values(slot, args, W, ldw, nl, R, o)) == status.OK
                assert list(o[:n_out]) == _flat(want), (slot, name)
                assert np.array_equal(W[:R[i_out] * ldw], W0[:R[i_out] * ldw])  # inputs
                block = W.reshape(-1, ldw)
                assert np.isnan(block[:, nl:][R[i_out]:]).all()  # lanes past nl untouched
                assert not np.isnan(block[R[i_out]:R[i_out] + n_out, :nl]).any()
                results[name] = block[R[i_out]:R[i_out] + n_out, :nl].copy()
            if slot in comp.addresses and slot in comp.functions:
                o = np.full(max(n_out, 1), np.nan)
                vals = _wrapper_values(slot, args, W0, ldw, nl, R, o)[:-4]
                assert _call(comp.functions[slot], True, vals) == status.OK
                assert list(o[:n_out]) == _flat(want)
            ref = np.array([_flat(scalar(*args, *_directions(slot, args, W0, ldw, c, R))[1])
                            for c in range(nl)]).T
            scale = np.abs(ref).max(axis=1, keepdims=True) + 1e-300
            for name, tol in (("compiled", 1e-12), ("python", 1e-12), ("fd", 1e-4)):
                err = np.abs(results[name] - ref) / scale
                assert err.max() <= tol, (slot, name, err.max())
            assert np.abs(results["compiled"] - results["python"]).max() <= 1e-13 * scale.max()
            assert results["compiled"][:, 0].tolist() == [0.0] * n_out  # zero direction
            checked += 1
    assert checked >= 6


def test_every_law_has_a_generated_tangent_and_the_layout_reserves_its_rows():
    """The wrappers of every built-in and the core call the laws' vector tangents (not central
    differences); the layout's law_tmp_rows is the largest any law of the combination needs,
    and the integrator's workspace has room for it."""
    reg = get_registry()
    for sub in SUBMODELS:
        src, laws, declared, n_state, digest, tan = sm._source_and_laws(sub)
        slots = [s for s in sm.slots_of(sub.role) if s in abi.TANGENT_ROWS]
        assert set(tan.vector) == set(slots) and not tan.fallbacks, sub.name
        for slot in slots:
            body = src.split(f"def {slot}_vt(")[1].split("\ndef ")[0]
            assert f"vt_{slot}(" in body and "law_" not in body
        assert tan.tmp_rows == max(v.tmp_rows for v in tan.vector.values())
    comb = mb.combination("hatze", "haeufle2014", "haeufle2014")
    k = kernel_for(comb)
    need = max(sm.tangent_rows(comb.submodel(r)) for r in ("activation", "eccentric", "series"))
    need = max(need, sm.tangent_rows(sm.CORE))
    assert need > 0 and k.layout[abi.L_LAW_TMP] == need
    rows = workspace_rows(k.layout)
    assert rows == workspace_rows(np.where(np.arange(abi.N_LAYOUT) == abi.L_LAW_TMP, 0,
                                           k.layout)) + need
    del reg


def test_the_digest_follows_the_generator(monkeypatch):
    """A sub-model's wrappers are rebuilt when the tangent generator changes."""
    sub = get_registry().get("series", "haeufle2014")
    before = sm.submodel_digest(sub)
    monkeypatch.setattr(autodiff, "GENERATOR_VERSION", autodiff.GENERATOR_VERSION + "-edited")
    assert sm.submodel_digest(sub) != before


# ---- a law without automatic derivatives -----------------------------------------------------------
ZAJAC = get_registry().get("activation", "zajac")


class LgammaZajac(type(ZAJAC)):
    """Zajac's activation dynamics with τ written as Γ(τ + 1)/Γ(τ) (= τ): the same model,
    through a function without a derivative rule (math.lgamma)."""

    name = "lgamma-zajac"

    @staticmethod
    def derivative(x, sigma, l_ce, ce, p):
        tau = math.exp(math.lgamma(p.tau + 1.0) - math.lgamma(p.tau))
        dq = x[0] - p.q0
        return ((sigma - sigma * (1.0 - p.beta) * dq - p.beta * dq) / tau,)


def _before_lengthening(out, times, t_on):
    lengthening = np.nonzero((times > t_on) & (out[2] > 0.0))[0]
    return times < times[lengthening[0] - 1] if len(lengthening) else np.ones(times.size, bool)


def test_a_law_without_derivatives_gets_central_differences_with_one_warning():
    """lgamma has no derivative rule: that law's tangent wrapper takes central differences
    (the sub-model's other laws keep theirs), with one TangentWarning naming the sub-model,
    the law and why; the combination's sensitivities equal, to that accuracy, those of the
    built-in Zajac model, the same model differentiated automatically (on the samples before
    the CE lengthens: see test_sensitivities_after_the_ce_starts_lengthening)."""
    reg = get_registry()
    sub = LgammaZajac()
    with pytest.warns(TangentWarning) as caught:
        comb = Combination(sub, reg.get("eccentric", "haeufle2014"),
                           reg.get("series", "haeufle2014"), presets=reg.presets)
        k = kernel_for(comb)
    msgs = [str(w.message) for w in caught if issubclass(w.category, TangentWarning)]
    assert len(msgs) == 1
    assert "activation sub-model 'lgamma-zajac'" in msgs[0]
    assert "law 'derivative'" in msgs[0] and "math.lgamma" in msgs[0]
    assert "LgammaZajac.derivative" in msgs[0] and "central differences" in msgs[0]
    parts = {p.role: p for p in k.submodels}
    assert set(parts["activation"].tangent_fallbacks) == {"act_derivative"}
    with warnings.catch_warnings():
        warnings.simplefilter("error", TangentWarning)  # once per sub-model
        sm.wrappers_for(sub, False)
    ref = mb.combination("zajac", "haeufle2014", "haeufle2014")
    kr = kernel_for(ref)
    vec = np.array(ref.parameters("piglet").vector)
    dirs = np.array([ref.vector_index(n) for n in ref.fitted_by_default()] + [-1, -2])
    times = np.arange(0.0, 0.4001, 0.002)
    got = {}
    for name, kern in (("lgamma", k), ("builtin", kr)):
        out = np.empty((8 + kern.n_state, times.size))
        dF = np.full((len(dirs), times.size), np.nan)
        s = kern.simulate(vec, 0.0615, 0.05, 0.25, 0.4, times, 1e-10, 1e-12, 1e-11, 100000, out,
                          np.zeros(status.INFO_SIZE), dirs, dF)
        assert s == status.OK
        got[name] = (out.copy(), dF)
    assert np.abs(got["lgamma"][0][0] - got["builtin"][0][0]).max() <= 1e-9
    window = _before_lengthening(got["builtin"][0], times, 0.05)
    scale = np.abs(got["builtin"][1]).max(axis=1)
    err = np.abs(got["lgamma"][1] - got["builtin"][1])[:, window].max(axis=1) / scale
    assert err.max() <= 1e-5, err
    assert err.max() > 0.0  # central differences, not the same tangent


# ---- whole ICEs ----------------------------------------------------------------------------------------
def test_an_ice_that_turns_stiff_integrates_its_sensitivities_with_the_radau_stages():
    """Undamped near the eccentric asymptote the ICE turns stiff (the Radau method takes
    over); its sensitivities go on with the Radau stages and match central differences of whole
    ICEs (Richardson-extrapolated from relative steps 1e-2 and 5e-3, at rtol 1e-11): they
    used to be reported missing (SENS_STIFF) and the fit fell back to differences of k + 1
    stiff ICEs per trial."""
    comb = mb.combination("zajac", "exponential", "undamped")
    k = kernel_for(comb)
    vec = np.array(comb.parameters("piglet").vector)
    names = comb.fitted_by_default()
    idx = [comb.vector_index(n) for n in names]
    dirs = np.array(idx + [-1, -2])
    times = np.round(np.arange(301) * 5e-3, 12)
    l_mtc = 0.0633

    def ice(v, t_on=0.1, t_off=1.1, d=None, rtol=2e-8):
        out = np.empty((8 + k.n_state, times.size))
        info = np.zeros(status.INFO_SIZE)
        dF = np.full((0 if d is None else len(d), times.size), np.nan)
        s = k.simulate(v, l_mtc, t_on, t_off, 1.5, times, rtol, 1e-10 * rtol / 2e-8,
                       1e-9 * rtol / 2e-8, 200000, out, info, d, dF)
        assert s == status.OK
        return out[0], dF, info

    plain, _, info = ice(vec)
    assert info[status.INFO_STIFF_STEPS] > 0
    forces, dF, info = ice(vec, d=dirs)
    assert info[status.INFO_STIFF_STEPS] > 0
    np.testing.assert_allclose(forces, plain, rtol=0, atol=1e-8)
    keep = (np.abs(times - 0.1) > 6e-3) & (np.abs(times - 1.1) > 6e-3)

    def central(c, rel):
        if c < len(idx):
            h = rel * abs(vec[idx[c]])
            vp, vm = vec.copy(), vec.copy()
            vp[idx[c]] += h
            vm[idx[c]] -= h
            return (ice(vp, rtol=1e-11)[0] - ice(vm, rtol=1e-11)[0]) / (2 * h)
        h = rel * 1e-3
        on = (0.1 + h, 0.1 - h) if c == len(idx) else (0.1, 0.1)
        off = (1.1 + h, 1.1 - h) if c > len(idx) else (1.1, 1.1)
        return (ice(vec, on[0], off[0], rtol=1e-11)[0]
                - ice(vec, on[1], off[1], rtol=1e-11)[0]) / (2 * h)

    errors = {}
    for c, name in enumerate(names + ["t_on", "t_off"]):
        d1, d2 = central(c, 1e-2), central(c, 5e-3)
        ref = (4 * d2 - d1) / 3
        errors[name] = float(np.abs(dF[c] - ref)[keep].max() / np.abs(ref).max())
    # measured: 1e-6..1.3e-5 of the column's range; activation.q0 4e-5, the differences' own
    # error (its steps of 1e-6 move F_MTC by little more than the stiff ICEs' noise)
    worst = max(v for n, v in errors.items() if n != "t_off")
    assert worst <= 1e-4, errors
    # t_off: the relaxation crosses v_CE = 0, F_CE's kink (as in the non-stiff integrator,
    # test_sensitivities_after_the_ce_starts_lengthening)
    assert errors["t_off"] <= 1e-3, errors


def _combinations():
    reg = get_registry()
    out = [mb.combination(a, e, s) for a in ("hatze", "zajac")
           for e in ("haeufle2014", "exponential")
           for s in ("haeufle2014", "constant-damping", "undamped")]
    asym = _example("musclebench_asymmetric_activation").AsymmetricActivation()
    tanh = _example("musclebench_tanh_eccentric").TanhEccentric()
    eyring = _eyring()
    out += [Combination(asym, reg.get("eccentric", "haeufle2014"),
                        reg.get("series", "haeufle2014"), presets=reg.presets),
            Combination(reg.get("activation", "hatze"), tanh, reg.get("series", "haeufle2014"),
                        presets=reg.presets),
            Combination(reg.get("activation", "zajac"), reg.get("eccentric", "exponential"),
                        eyring, presets=reg.presets),
            Combination(asym, tanh, eyring, presets=reg.presets)]
    return out


COMBINATIONS = _combinations()
T_ON, T_OFF, T_END = 0.05, 0.25, 0.4
TIMES = np.round(np.arange(0.0, T_END + 1e-9, 0.002), 12)
LENGTHS = (0.0541, 0.0578, 0.0615, 0.0664)
RTOL = 1e-12
TARGET = 1e-6  # of each column's range


#: the differences' ICEs: at rtol 1e-12 (and 1e-13) their discretisation error still moves with
#: a small parameter such as q0 by 1e-6 of its column's range
RTOL_DIFF = 1e-14


def _ice(k, vec, l_mtc, t_on=T_ON, t_off=T_OFF, dirs=None, rtol=RTOL):
    out = np.empty((8 + k.n_state, TIMES.size))
    dF = np.full((0 if dirs is None else len(dirs), TIMES.size), np.nan)
    s = k.simulate(vec, l_mtc, t_on, t_off, T_END, TIMES, rtol, 1e-10 * rtol / 2e-8,
                   1e-9 * rtol / 2e-8, 200000, out, np.zeros(status.INFO_SIZE), dirs, dF)
    return s, out, dF


def _lengths(comb):
    """Lengths of the ICEs: the undamped exponential branch turns stiff at the shorter ones
    (tested apart: test_an_ice_that_turns_stiff_integrates_its_sensitivities_with_the_radau_stages)."""
    if comb.series.name == "undamped" and comb.eccentric.name == "exponential":
        return (0.0664, 0.0677)
    return LENGTHS


@pytest.fixture(scope="module", params=COMBINATIONS, ids=[c.name for c in COMBINATIONS])
def ice_errors(request):
    """For 20 states (4 lengths x parameter points: the piglet values and random points within
    ±10 % of them) of one combination, the sensitivities of F_MTC along every fitted-by-default
    parameter and both switching times against central differences of whole ICEs, as the
    largest error relative to the column's range: on the samples before the CE first
    lengthens after t_on, and on all samples (switching times excluded: F_MTC has a kink
    there). The differences are Richardson-extrapolated from steps h and h/2 (h = 3e-3 of the
    parameter, 1e-5 s for a switching time) and from h/2 and h/4; the difference of the two
    estimates (the differences' own error, mostly the ICEs' noise divided by h) is added to the
    tolerance."""
    comb = request.param
    k = kernel_for(comb)
    names = comb.fitted_by_default()
    idx = [comb.vector_index(n) for n in names]
    dirs = np.array(idx + [-1, -2], dtype=np.int64)
    specs = comb.specs()
    base = np.array(comb.parameters("piglet").vector, dtype=float)
    rng = np.random.default_rng(zlib.crc32(comb.name.encode()))
    errors = {"parameters": 0.0, "switching": 0.0, "full": 0.0}
    states = skipped = 0
    point = 0
    while states < 20 and point < 12:
        vec = base.copy()
        if point:
            for i, n in zip(idx, names):
                vec[i] = np.clip(vec[i] * rng.uniform(0.9, 1.1), specs[n].lower,
                                 specs[n].upper)
        point += 1
        for l_mtc in _lengths(comb):
            s, out, dF = _ice(k, vec, l_mtc, dirs=dirs)
            if s in (status.SENS_STIFF, status.BAD_TANGENT):  # reported: the caller falls back
                skipped += 1
                continue
            assert s == status.OK, (comb.name, s)
            states += 1
            keep = (np.abs(TIMES - T_ON) > 1e-9) & (np.abs(TIMES - T_OFF) > 1e-9)
            before = keep & _before_lengthening(out, TIMES, T_ON)
            # F_MTC has a kink in the parameters where v_CE changes sign (F_CE(v) has one at
            # v = 0): the samples next to a change are no test of a derivative
            change = np.nonzero(np.diff(np.sign(out[2])) != 0)[0]
            keep[change] = keep[change + 1] = False

            def diff(c, h):
                if c < len(idx):
                    vp, vm = vec.copy(), vec.copy()
                    vp[idx[c]] += h
                    vm[idx[c]] -= h
                    return (_ice(k, vp, l_mtc, rtol=RTOL_DIFF)[1][0]
                            - _ice(k, vm, l_mtc, rtol=RTOL_DIFF)[1][0]) / (2 * h)
                ton = (T_ON + h, T_ON - h) if c == len(idx) else (T_ON, T_ON)
                toff = (T_OFF + h, T_OFF - h) if c > len(idx) else (T_OFF, T_OFF)
                return (_ice(k, vec, l_mtc, ton[0], toff[0], rtol=RTOL_DIFF)[1][0]
                        - _ice(k, vec, l_mtc, ton[1], toff[1], rtol=RTOL_DIFF)[1][0]) / (2 * h)

            f_range = np.abs(out[0]).max()
            for c in range(len(dirs)):
                scale = np.abs(dF[c]).max()
                assert scale > 0.0, (comb.name, c)
                # the step: 3e-3 of the parameter, at least what keeps the ICEs' noise (about
                # 1e-12 of the force range) below 1e-7 of the column's range once divided by it
                h = max(3e-3 * abs(vec[idx[c]]), 1e-5 * f_range / scale) if c < len(idx) \
                    else 1e-5
                d1, d2, d4 = diff(c, h), diff(c, h / 2), diff(c, h / 4)
                r1, r2 = (4 * d2 - d1) / 3, (4 * d4 - d2) / 3
                err = np.maximum(np.abs(dF[c] - r2) - np.abs(r1 - r2), 0.0) / scale
                key = "parameters" if c < len(idx) else "switching"
                if err[before].max() > errors[key]:
                    j = int(np.argmax(np.where(before, err, -1.0)))
                    errors[key] = float(err[before].max())
                    errors[key + " at"] = ((names + ["t_on", "t_off"])[c], l_mtc, point - 1,
                                           float(TIMES[j]))
                if err[keep].max() > errors["full"]:
                    j = int(np.argmax(np.where(keep, err, -1.0)))
                    errors["full"] = float(err[keep].max())
                    errors["full at"] = ((names + ["t_on", "t_off"])[c], l_mtc, point - 1,
                                         float(TIMES[j]))
    assert states >= 20, (comb.name, states, skipped)
    return comb, errors


#: first-order activation: dq/dt jumps at a switch; the step size follows the state only and the
#: sensitivities' transient after the jump is integrated with too large steps
FIRST_ORDER = ("zajac", "asymmetric")


@pytest.mark.slow
def test_parameter_sensitivities_match_differences_of_whole_ices(ice_errors):
    comb, errors = ice_errors
    assert errors["parameters"] <= TARGET, errors


@pytest.mark.slow
def test_switching_time_sensitivities_match_differences_of_whole_ices(ice_errors, request):
    comb, errors = ice_errors
    if comb.activation.name in FIRST_ORDER:
        request.applymarker(pytest.mark.xfail(strict=True, reason=(
            "integrator: the step size follows the state alone; after the jump of dq/dt at a "
            "switch the sensitivities' transient is integrated with too large steps: 2e-5..2e-4 "
            "of the column's range at rtol 1e-12 (with the sensitivities in the error norm: "
            "1e-9, at twice the steps)")))
    assert errors["switching"] <= TARGET, errors


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason=(
    "integrator: a DP5 step straddles v_CE = 0, where F_CE(v) has a kink (the relaxation's "
    "crossing into lengthening): the sensitivities after it are off by 5e-5..3e-4 of their "
    "range at rtol 1e-12, for every combination (locating the crossing and restarting there, "
    "as at the switching times, would remove it; error control on the sensitivities does not)"))
def test_sensitivities_after_the_ce_starts_lengthening(ice_errors):
    comb, errors = ice_errors
    assert errors["full"] <= TARGET, errors
