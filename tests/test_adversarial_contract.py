"""Adversarial corpus, part 5: plugins that break the contract of their role.

Each case is a plugin that, before these checks, gave a silently wrong result or a message
pointing at the wrong thing:

- which of two alternative laws runs is explicit (a subclass's ``force`` is not hidden by an
  inherited ``hyperbola``, nor its ``sde_force`` by an inherited ``damping``);
- the attributes every law reads (``p.*``, ``ce.*``, ``x[i]``; directly, through an alias or in
  a helper) are checked when the plugin registers, naming the valid ones;
- a parameter reaches a fit only with the bounds its validation enforces (every way of
  declaring one without them is refused when the plugin registers);
- the role contracts (an eccentric branch continuous at v = 0 and non-decreasing, the SEE zero
  up to its slack length and non-decreasing, the SDE non-decreasing, the activation at rest)
  are checked at registration for the defaults, and by the kernel at the start of every ICE
  for the values it is given (presets, --set, every step of a fit); a root solve that finds no
  root (a jump of the force residual) is an error, not a number;
- messages name the reason a sub-model is missing, and the law, the value it returned and the
  state when a law returns a negative force;
- a plugin can add its sub-model's values to another plugin's preset, never change the owner's.

The expectations are independent of the code under test: the forces of built-in sub-models
whose laws the plugins copy, hand-derived values, the parameter declarations themselves.
"""
from __future__ import annotations

import math
import random
import types
from typing import Annotated

import numpy as np
import pytest
from pydantic import BaseModel, Field, computed_field, field_validator

import musclebench as mb
from musclebench import EccentricBranch, ParameterSet, hookimpl, param
from musclebench.errors import PluginError, SimulationError
from musclebench.kernel import contract, status
from musclebench.kernel.laws import laws_of
from musclebench.model.combination import Combination
from musclebench.model.elements import CEParameters
from musclebench.presets import Preset
from musclebench.protocol import Protocol
from musclebench.registry import build_registry
from musclebench.simulate import simulate_ice
from musclebench_plugins.activation.zajac import Zajac
from musclebench_plugins.eccentric.exponential import Exponential
from musclebench_plugins.eccentric.haeufle2014 import EccentricParameters, Haeufle2014
from musclebench_plugins.series._see import d_max
from musclebench_plugins.series.constant_damping import ConstantDamping
from musclebench_plugins.series.haeufle2014 import Haeufle2014Series

from conftest import ROOT, run_cli

#: A short ICE (stimulated 10–50 ms, relaxed to 0.3 s): quick even uncompiled.
SHORT = Protocol(t_on=0.01, t_off=0.05, t_end=0.3)
SHORT_TIMES = np.round(np.arange(0.0, 0.3, 0.01), 12)


def plugin(name: str, *submodels, presets=()) -> types.ModuleType:
    """A throw-away plugin module registering ``submodels`` and ``presets``."""
    mod = types.ModuleType(name)
    mod.register_submodels = hookimpl(lambda register: [register(s) for s in submodels])
    if presets:
        mod.register_presets = hookimpl(lambda register: [register(p) for p in presets])
    return mod


def problems(reg, plugin_name: str) -> str:
    return " | ".join(p.message for p in reg.problems if p.plugin == plugin_name)


def builtin(role: str, name: str):
    return mb.get_registry().get(role, name)


def combination(activation=None, eccentric=None, series=None) -> Combination:
    return Combination(activation or builtin("activation", "zajac"),
                       eccentric or builtin("eccentric", "haeufle2014"),
                       series or builtin("series", "haeufle2014"),
                       presets=mb.get_registry().presets)


def exponential_force(v, q, fisom, a_rel, b_rel, ce, p):
    """The built-in exponential branch, written out (the expectation of the cases below)."""
    qf = q * fisom
    v_e = qf * (p.F_e - 1.0) * ce.l_opt * b_rel / (p.S_e * (qf + a_rel))
    return qf * (p.F_e - (p.F_e - 1.0) * math.exp(-v / v_e))


# -- 3. which of two alternative laws runs is explicit -----------------------------------------
class HyperbolaThenForce(Haeufle2014):
    """Inherits Haeufle's closed-form ``hyperbola`` and defines the exponential ``force``."""

    name = "hyperbola-then-force"

    @staticmethod
    def force(v, q, fisom, a_rel, b_rel, ce, p):
        return exponential_force(v, q, fisom, a_rel, b_rel, ce, p)


class ForceThenHyperbola(Exponential):
    """Inherits the exponential ``force`` and defines Haeufle's ``hyperbola``."""

    name = "force-then-hyperbola"

    @staticmethod
    def hyperbola(q, fisom, a_rel, b_rel, ce, p):
        qf = q * fisom
        return -p.F_e * qf, qf * (1.0 - p.F_e) / (qf + a_rel) * b_rel / p.S_e


class DampingThenSDE(ConstantDamping):
    """Inherits linear ``damping`` and defines an SDE force twice the constant damping's."""

    name = "damping-then-sde"

    @staticmethod
    def sde_force(dv, f_ce_pee, ce, p):
        return 2.0 * d_max(p.D_SE, ce) * dv


def _ice(comb, values=None, backend="python"):
    return simulate_ice(comb, comb.parameters("piglet", values or {}), 0.0615, SHORT,
                        times=SHORT_TIMES, backend=backend).F_MTC


def test_subclass_force_wins_over_inherited_hyperbola():
    """Haeufle subclass with the exponential force: the ICE is the built-in exponential's to
    1e-9 N, not Haeufle's (before: Haeufle's to 1e-9 N, the force silently ignored)."""
    sub = HyperbolaThenForce()
    laws = laws_of(sub)
    assert laws["force"] is HyperbolaThenForce.__dict__["force"].__func__
    assert laws["hyperbola"] is None
    got = _ice(combination(eccentric=sub), backend="compiled")
    expo = _ice(combination(eccentric=builtin("eccentric", "exponential")), backend="compiled")
    hyp = _ice(combination(eccentric=builtin("eccentric", "haeufle2014")), backend="compiled")
    assert np.max(np.abs(expo - hyp)) > 0.05  # the two branches are told apart by this ICE
    np.testing.assert_allclose(got, expo, rtol=0, atol=1e-9)


def test_subclass_hyperbola_wins_over_inherited_force():
    sub = ForceThenHyperbola()
    assert laws_of(sub)["force"] is None
    got = _ice(combination(eccentric=sub))
    hyp = _ice(combination(eccentric=builtin("eccentric", "haeufle2014")))
    np.testing.assert_allclose(got, hyp, rtol=0, atol=1e-9)


def test_subclass_sde_force_wins_over_inherited_damping():
    """An SDE force law twice the inherited linear damping's equals constant damping with twice
    D_SE (before: the damping silently won). The SDE law's velocity comes from the iterative
    root solve, the damping's from the closed form: they agree to the solver's tolerance."""
    sub = DampingThenSDE()
    assert laws_of(sub)["damping"] is None
    got = _ice(combination(series=sub))
    ref = combination(series=builtin("series", "constant-damping"))
    twice = _ice(ref, {"series.D_SE": 0.6})
    once = _ice(ref)
    assert np.max(np.abs(twice - once)) > 1e-3
    np.testing.assert_allclose(got, twice, rtol=0, atol=1e-7)


def test_two_alternatives_in_one_class_are_refused():
    class Both(EccentricBranch):
        name = "both"
        Parameters = EccentricParameters
        force = staticmethod(exponential_force)
        hyperbola = Haeufle2014.__dict__["hyperbola"]

    class BothSeries(Haeufle2014Series):
        name = "both-series"

        @staticmethod
        def sde_force(dv, f_ce_pee, ce, p):
            return dv

        @staticmethod
        def damping(ce, p):
            return 1.0, 1.0

    reg = build_registry([plugin("mb_both", Both(), BothSeries())], entry_points=False)
    msg = problems(reg, "mb_both")
    assert "Both defines both laws 'force' and 'hyperbola'" in msg, msg
    assert "BothSeries defines both laws 'sde_force' and 'damping'" in msg, msg
    assert reg.names("eccentric") == [] and reg.names("series") == []


def test_a_law_set_on_the_instance_is_refused():
    """The kernel is composed from the class's laws: an instance attribute would be ignored."""
    sub = Exponential()
    sub.name = "instance-law"
    sub.force = staticmethod(lambda v, q, fisom, a_rel, b_rel, ce, p: q * fisom)
    reg = build_registry([plugin("mb_instance", sub)], entry_points=False)
    assert "law 'force' is set on the instance" in problems(reg, "mb_instance")
    comb = combination(eccentric=sub)
    with pytest.raises(PluginError, match="set on the instance"):
        simulate_ice(comb, comb.parameters("piglet"), 0.0615)


# -- 4a. the attributes a law reads ------------------------------------------------------------
def _zajac_with(law: str, source: str):
    """A Zajac subclass whose law ``law`` is ``source`` (the body of the law, one expression)."""
    args = {"initial_state": "p", "derivative": "x, sigma, l_ce, ce, p",
            "activity": "x, l_ce, ce, p"}[law]
    ns = {}
    exec(f"def {law}({args}):\n    return {source}\n", ns)
    return type(f"Bad_{law}", (Zajac,), {"name": f"bad-{law}", law: staticmethod(ns[law])})()


MISREADS = [
    # (role, law, sub-model, what the message must say)
    ("activation", "initial_state",
     lambda: _zajac_with("initial_state", "(p.qo,)"), "reads p.qo"),
    ("activation", "derivative",
     lambda: _zajac_with("derivative", "((sigma - x[0]) / p.tua,)"), "reads p.tua"),
    ("activation", "activity",
     lambda: _zajac_with("activity", "x[0] * ce.l_opt / ce.lopt"), "reads ce.lopt"),
]


class MisspeltForce(Exponential):
    name = "misspelt-force"

    @staticmethod
    def force(v, q, fisom, a_rel, b_rel, ce, p):
        return q * fisom * (1.0 + v / (ce.l_opt * b_rel * p.Se))


class MisspeltHyperbola(Haeufle2014):
    name = "misspelt-hyperbola"

    @staticmethod
    def hyperbola(q, fisom, a_rel, b_rel, ce, p):
        return -p.Fe * q * fisom, -b_rel


class MisspeltSEE(Haeufle2014Series):
    name = "misspelt-see"

    @staticmethod
    def see_force(l_see, p):
        return max(l_see - p.l_SEE, 0.0)


class MisspeltSlack(Haeufle2014Series):
    name = "misspelt-slack"

    @staticmethod
    def slack_length(p):
        return p.lSEE0


class MisspeltDamping(Haeufle2014Series):
    name = "misspelt-damping"

    @staticmethod
    def damping(ce, p):
        return p.D_SE * ce.Fmax, p.R_SE


class MisspeltSDE(Haeufle2014Series):
    name = "misspelt-sde"
    damping = None  # the SDE force law instead

    @staticmethod
    def sde_force(dv, f_ce_pee, ce, p):
        return p.D * dv


MISREADS += [
    ("eccentric", "force", MisspeltForce, "reads p.Se"),
    ("eccentric", "hyperbola", MisspeltHyperbola, "reads p.Fe"),
    ("series", "see_force", MisspeltSEE, "reads p.l_SEE,"),
    ("series", "slack_length", MisspeltSlack, "reads p.lSEE0"),
    ("series", "damping", MisspeltDamping, "reads ce.Fmax"),
    ("series", "sde_force", MisspeltSDE, "reads p.D,"),
]


@pytest.mark.parametrize("role, law, make, words", MISREADS,
                         ids=[f"{r}.{law}" for r, law, _, _ in MISREADS])
def test_a_misread_attribute_is_refused_at_registration_naming_the_valid_ones(
        role, law, make, words):
    """Every law of every role: a read of a parameter that does not exist is found when the
    plugin registers (before: at the first ICE, as an AttributeError without the valid names,
    after a compilation failure and a switch to the uncompiled path)."""
    sub = make()
    reg = build_registry([plugin("mb_misread", sub)], entry_points=False)
    msg = problems(reg, "mb_misread")
    assert words in msg and law in msg and repr(sub.name) in msg, msg
    record = words.split()[1].split(".")[0]
    known = CEParameters.model_fields if record == "ce" else sub.Parameters.model_fields
    assert f"({record}: {', '.join(known)})" in msg, msg
    assert sub.name not in reg.names(role)
    # used without a registry, the kernel refuses it before compiling anything
    comb = combination(**{role: sub})
    with pytest.raises(PluginError, match=words.split()[1].rstrip(",")):
        simulate_ice(comb, comb.parameters("piglet"), 0.0615)


def _helper_reading_ce(dmax_scale, ce):
    return dmax_scale * ce.F_max * ce.A_rel0 / (ce.l_opt * ce.B_rel)  # B_rel: misspelt


class HelperMisread(Haeufle2014Series):
    name = "helper-misread"

    @staticmethod
    def damping(ce, p):
        return _helper_reading_ce(p.D_SE, ce), p.R_SE


class AliasMisread(Exponential):
    name = "alias-misread"

    @staticmethod
    def force(v, q, fisom, a_rel, b_rel, ce, p):
        params = p
        return q * fisom * (1.0 + v * params.S_E)


class GetattrMisread(Exponential):
    name = "getattr-misread"

    @staticmethod
    def force(v, q, fisom, a_rel, b_rel, ce, p):
        return q * fisom * (1.0 + v * getattr(p, "Fe"))


class StateIndex(Zajac):
    name = "state-index"

    @staticmethod
    def activity(x, l_ce, ce, p):
        return x[1]


class Assigns(Zajac):
    name = "assigns"

    @staticmethod
    def initial_state(p):
        p.q0 = 0.0
        return (p.q0,)


class WrongArity(Zajac):
    name = "wrong-arity"

    @staticmethod
    def derivative(x, sigma, ce, p):
        return ((sigma - x[0]) / p.tau,)


def test_reads_through_helpers_aliases_getattr_and_state_indices_are_checked():
    subs = [HelperMisread(), AliasMisread(), GetattrMisread(), StateIndex(), Assigns(),
            WrongArity()]
    reg = build_registry([plugin("mb_misreads", *subs)], entry_points=False)
    msg = problems(reg, "mb_misreads")
    assert "reads ce.B_rel (in its helper" in msg and "_helper_reading_ce" in msg, msg
    assert "reads p.S_E, which is not a parameter of eccentric 'alias-misread'" in msg, msg
    assert "reads p.Fe, which is not a parameter of eccentric 'getattr-misread'" in msg, msg
    assert "reads x[1], but the state has 1 entry (q)" in msg, msg
    assert "assigns p.q0" in msg and "read-only" in msg, msg
    assert "WrongArity.derivative" in msg and "5 arguments (x, sigma, l_ce, ce, p)" in msg, msg
    for sub in subs:
        assert sub.name not in reg.names(sub.role)


def test_a_law_without_source_is_checked_from_its_bytecode():
    ns = {}
    exec(compile("def force(v, q, fisom, a_rel, b_rel, ce, p):\n    return q * fisom * p.F_ee\n",
                 "<generated>", "exec"), ns)
    sub = type("Generated", (Exponential,), {"name": "generated",
                                             "force": staticmethod(ns["force"])})()
    msg = " ".join(contract.law_problems(sub))
    assert "reads p.F_ee" in msg and "(p: S_e, F_e)" in msg, msg


def _example(name: str):
    import importlib.util

    pkg = name.replace("-", "_")
    path = ROOT / "examples" / name / "src" / pkg / "__init__.py"
    spec = importlib.util.spec_from_file_location(f"{pkg}_contract_test", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _all_known_submodels():
    reg = mb.get_registry()
    subs = [sm for d in reg.submodels.values() for sm in d.values()
            if reg.providers[(sm.role, sm.name)].package == "musclebench"]
    subs.append(_example("musclebench-asymmetric-activation").AsymmetricActivation())
    subs.append(_example("musclebench-tanh-eccentric").TanhEccentric())
    return subs


def test_no_false_alarm_for_the_builtins_and_the_examples_at_any_values():
    """The built-ins and both example plugins keep every check: the static one, and the role
    contracts at their defaults and at 100 random values within the bounds (the core's too),
    run as the kernel runs them."""
    rng = random.Random(20240611)
    for sub in _all_known_submodels():
        assert contract.check_submodel(sub) == [], sub
        ns = contract._role_namespace(sub)
        check = ns[f"{sub.role}_contract"]
        for _ in range(100):
            ce = CEParameters(**{k: rng.uniform(f.json_schema_extra["lower"],
                                                f.json_schema_extra["upper"])
                                 for k, f in CEParameters.model_fields.items()})
            own = sub.Parameters(**{k: rng.uniform(f.json_schema_extra["lower"],
                                                   f.json_schema_extra["upper"])
                                    for k, f in sub.Parameters.model_fields.items()})
            assert check(ce, own)[0] == status.OK, (sub, ce, own, check(ce, own))


# -- 4b. a parameter without bounds never reaches a fit ----------------------------------------
class _Base(ParameterSet):
    stiffness: float = param(1.0, 0.5, 2.0, "1", "a bounded parameter")


class UnitOnly(ParameterSet):
    stiffness: float = Field(1.0, json_schema_extra={"unit": "1"})


class InfiniteBounds(ParameterSet):
    stiffness: float = Field(1.0, json_schema_extra={"unit": "1", "lower": -math.inf,
                                                     "upper": math.inf})


class NaNBound(ParameterSet):
    stiffness: float = Field(1.0, json_schema_extra={"unit": "1", "lower": math.nan,
                                                     "upper": 2.0})


class BoundsNotEnforced(ParameterSet):
    stiffness: float = Field(1.0, json_schema_extra={"unit": "1", "lower": 0.5, "upper": 2.0})


class DefaultOutside(ParameterSet):
    stiffness: float = Field(50.0, ge=0.5, le=2.0,
                             json_schema_extra={"unit": "1", "lower": 0.5, "upper": 2.0})


class OverridePlain(_Base):
    stiffness: float = 5.0


class OverrideKeepingTheDeclaration(_Base):
    stiffness: float = Field(1.5, json_schema_extra={"unit": "1", "lower": 0.5, "upper": 2.0})


class WidenedByAnnotated(ParameterSet):
    stiffness: Annotated[float, Field(ge=-1e300)] = param(1.0, 0.5, 2.0, "1", "widened")


class IntegerField(ParameterSet):
    stiffness: int = param(1.0, 1.0, 3.0, "1", "an integer")


class ScalingValidator(_Base):
    @field_validator("stiffness")
    @classmethod
    def _scale(cls, v):
        return 2.0 * v


class Computed(_Base):
    @computed_field
    @property
    def doubled(self) -> float:
        return 2.0 * self.stiffness


class ExtraAllowed(_Base):
    model_config = dict(frozen=True, extra="allow")


class Mutable(_Base):
    model_config = dict(frozen=False, extra="forbid")


class _Mixin(BaseModel):
    stiffness: float = 1.0


class FromMixin(ParameterSet, _Mixin):
    pass


BOUNDS_ROUTES = [
    (UnitOnly, "not declared with musclebench.param()"),
    (InfiniteBounds, "bounds [-inf, inf]"),
    (NaNBound, "bounds [nan, 2.0]"),
    (BoundsNotEnforced, "outside its bounds [0.5, 2] is accepted"),
    (DefaultOutside, "default 50.0"),
    (OverridePlain, "not declared with musclebench.param()"),
    (OverrideKeepingTheDeclaration, "outside its bounds [0.5, 2] is accepted"),
    (WidenedByAnnotated, "outside its bounds [0.5, 2] is accepted"),
    (IntegerField, "not float"),
    (ScalingValidator, "validation turns 0.5 into 1.0"),
    (Computed, "'doubled'"),
    (ExtraAllowed, "extra='allow'"),
    (Mutable, "frozen"),
    (FromMixin, "not declared with musclebench.param()"),
]


@pytest.mark.parametrize("model, words", BOUNDS_ROUTES, ids=[m.__name__ for m, _ in BOUNDS_ROUTES])
def test_every_route_to_an_unbounded_parameter_is_refused_at_registration(model, words):
    """Before: most of these registered, and a fit drew its starts from bounds that are not
    the ones enforced (or from [-inf, inf]: NaN)."""
    sub = type(f"With{model.__name__}", (Zajac,), {
        "name": f"with-{model.__name__.lower()}", "Parameters": model,
        "fitted_by_default": ()})()
    reg = build_registry([plugin("mb_bounds", sub)], entry_points=False)
    msg = problems(reg, "mb_bounds")
    assert f"activation {sub.name!r}" in msg and model.__qualname__ in msg, msg
    assert words in msg, msg
    if model is not Computed and "model_config" not in msg:
        assert "'stiffness'" in msg, msg
    assert reg.names("activation") == []


def test_a_hand_built_combination_with_an_unbounded_parameter_cannot_be_fitted():
    """Without a registry the same check refuses the fit before its first start is drawn."""
    from musclebench.fit.problem import FitProblem

    class Unbounded(Zajac):
        name = "unbounded"
        Parameters = InfiniteBounds
        fitted_by_default = ("stiffness",)

        @staticmethod
        def initial_state(p):
            return (1e-4,)

        @staticmethod
        def derivative(x, sigma, l_ce, ce, p):
            return (p.stiffness * (sigma - x[0]),)

    ds = mb.load_dataset(mb.data.default_dataset_path()).subset(["h100"])
    with pytest.raises(PluginError, match="'stiffness' has bounds \\[-inf, inf\\]"):
        FitProblem(ds, combination(activation=Unbounded()), fit=["activation.stiffness"])


# -- 4c. the role contracts ----------------------------------------------------------------------
class Jump(Exponential):
    """The exponential branch 30 % above q F_isom from v = 0⁺ on."""

    name = "jump"

    @staticmethod
    def force(v, q, fisom, a_rel, b_rel, ce, p):
        return 1.3 * exponential_force(v, q, fisom, a_rel, b_rel, ce, p)


class JumpAboveSe5(Exponential):
    """Continuous at its defaults (S_e = 2), 30 % above q F_isom at v = 0⁺ for S_e > 5."""

    name = "jump-above-se5"

    @staticmethod
    def force(v, q, fisom, a_rel, b_rel, ce, p):
        f = exponential_force(v, q, fisom, a_rel, b_rel, ce, p)
        return 1.3 * f if p.S_e > 5.0 else f


class Decreasing(Exponential):
    name = "decreasing"

    @staticmethod
    def force(v, q, fisom, a_rel, b_rel, ce, p):
        return q * fisom * (1.0 + 0.5 * math.sin(v / (ce.l_opt * b_rel)))


class Pole(Haeufle2014):
    name = "pole"

    @staticmethod
    def hyperbola(q, fisom, a_rel, b_rel, ce, p):
        return -p.F_e * q * fisom, 0.5 * b_rel  # B_rel_e > 0: a pole at v = l_opt B_rel_e / 2


class SagSEE(Haeufle2014Series):
    name = "sag-see"

    @staticmethod
    def see_force(l_see, p):
        if l_see <= p.l_SEE0:
            return 0.0
        x = (l_see - p.l_SEE0) / p.l_SEE0  # sags between 10 % and 30 % stretch
        return p.dF_SEE0 * (x if x < 0.1 else 0.1 - 0.5 * (x - 0.1) if x < 0.3 else x - 0.3)


class TautSEE(Haeufle2014Series):
    name = "taut-see"

    @staticmethod
    def see_force(l_see, p):
        return p.dF_SEE0 * l_see / p.l_SEE0  # positive below the slack length


class NegativeSDE(Haeufle2014Series):
    name = "negative-sde"
    damping = None

    @staticmethod
    def sde_force(dv, f_ce_pee, ce, p):
        return -d_max(p.D_SE, ce) * dv


class ShareAboveOne(Haeufle2014Series):
    name = "share-above-one"

    @staticmethod
    def damping(ce, p):
        return d_max(p.D_SE, ce), 1.0 + p.R_SE


class Restless(Zajac):
    name = "restless"

    @staticmethod
    def initial_state(p):
        return (0.5 * p.q0,)  # below the rest q0 the Zajac derivative is not zero


CONTRACTS = [
    (Jump, "discontinuous at v = 0", "but the concentric branch ends at q*F_isom"),
    (Decreasing, "decreases with the lengthening speed", "several roots"),
    (Pole, "B_rel_e < 0", "pole"),
    (SagSEE, "decreases with the SEE length", "must not decrease"),
    (TautSEE, "not zero at or below its slack length", "returned"),
    (NegativeSDE, "decreases with the SEE elongation rate", "several roots"),
    (ShareAboveOne, "R_SE = 1.01", "[0, 1]"),
    (Restless, "dq/dt = 0.001 with sigma = 0 at the state its law Restless.initial_state",
     "must be at rest"),
]


@pytest.mark.parametrize("cls, words, more", CONTRACTS, ids=[c.__name__ for c, _, _ in CONTRACTS])
def test_a_broken_role_contract_is_refused_at_registration(cls, words, more):
    """At the defaults (before: every one of these registered and simulated)."""
    sub = cls()
    reg = build_registry([plugin("mb_contract", sub)], entry_points=False)
    msg = problems(reg, "mb_contract")
    assert msg.startswith(f"{sub.role} {sub.name!r}: its law "), msg
    assert words in msg and more in msg, msg
    assert "at its default parameter values" in msg, msg
    assert sub.name not in reg.names(sub.role)


@pytest.mark.parametrize("backend", ["compiled", "python"])
def test_a_discontinuous_branch_is_refused_by_the_kernel_at_the_start_of_an_ice(backend):
    """Used without a registry, the kernel's check (compiled or not) refuses the ICE and the
    message names the law, the state of the grid and both values (before: an ICE whose
    F_CE was 1.8 N off the force balance)."""
    comb = combination(eccentric=Jump())
    with pytest.raises(SimulationError) as err:
        simulate_ice(comb, comb.parameters("piglet"), 0.0615, SHORT, times=SHORT_TIMES,
                     backend=backend)
    msg = str(err.value)
    assert "eccentric sub-model 'jump': its law Jump.force is discontinuous at v = 0" in msg
    assert "at the parameter values of this ICE" in msg, msg
    # the values it names are the law's own: 1.3 q F_isom against q F_isom at that state
    f = float(msg.split("F_CE/F_max = ")[1].split()[0])
    qf = float(msg.split("q*F_isom = ")[1].split()[0])
    assert f == pytest.approx(1.3 * qf, rel=1e-4), msg


def test_a_branch_discontinuous_only_at_other_values_is_refused_wherever_they_are_set():
    """Registered (continuous at its defaults), the branch is refused by every route that sets
    S_e > 5: --set (values), a preset, and a step of a fit (the forward model at x)."""
    from musclebench.forward import FreeParameter, ForwardModel, TrialSetup

    sub = JumpAboveSe5()
    reg = build_registry([plugin("mb_se5", sub, presets=[
        Preset("steep", "S_e = 6", {"eccentric": {"S_e": 6.0}})])])
    assert problems(reg, "mb_se5") == ""
    comb = mb.combination("zajac", "jump-above-se5", "haeufle2014", registry=reg)
    ok = simulate_ice(comb, comb.parameters("piglet"), 0.0615, SHORT, times=SHORT_TIMES,
                      backend="python").F_MTC
    assert np.max(ok) > 1.0
    for params in (comb.parameters("piglet", {"eccentric.S_e": 6.0}),
                   comb.parameters("steep")):
        with pytest.raises(SimulationError, match="discontinuous at v = 0"):
            simulate_ice(comb, params, 0.0615, SHORT, times=SHORT_TIMES, backend="python")
    base = comb.parameters("piglet")
    fm = ForwardModel(comb, base, [TrialSetup("t", 0.0615, SHORT_TIMES, SHORT)],
                      [FreeParameter("eccentric.S_e", 2.0, 1.0, 10.0, "1")], backend="python")
    assert np.max(fm.trial_forces(np.array([4.9]), 0)) > 1.0
    with pytest.raises(SimulationError, match="discontinuous at v = 0"):
        fm.trial_forces(np.array([5.1]), 0)


class Coulomb(Haeufle2014Series):
    """Linear damping plus a Coulomb friction jump at dv = 0: non-decreasing, but no velocity
    balances the forces while the residual is inside the jump."""

    name = "coulomb"
    damping = None

    @staticmethod
    def sde_force(dv, f_ce_pee, ce, p):
        return d_max(p.D_SE, ce) * dv + (0.5 if dv > 0.0 else -0.5 if dv < 0.0 else 0.0)


def test_a_jump_of_the_force_residual_is_an_error_not_a_number():
    """Before: the root solve settled next to the jump and returned it as the CE velocity,
    with F_CE off the force balance by up to 0.5 N."""
    comb = combination(series=Coulomb())
    with pytest.raises(SimulationError) as err:
        simulate_ice(comb, comb.parameters("piglet"), 0.0615, SHORT, times=SHORT_TIMES,
                     backend="python")
    msg = str(err.value)
    assert "no CE velocity balances the forces at t = " in msg, msg
    assert "jumps across zero" in msg and "'coulomb'" in msg, msg


# -- 7. messages that point to the right thing ----------------------------------------------
class NegativeAtLowActivity(Exponential):
    """The exponential branch, but -0.25 (a negative force) below q = 0.03 (reached while the
    muscle relaxes; not on the grid of states checked at the start)."""

    name = "negative-low-q"

    @staticmethod
    def force(v, q, fisom, a_rel, b_rel, ce, p):
        return exponential_force(v, q, fisom, a_rel, b_rel, ce, p) if q > 0.03 else -0.25


def test_a_negative_force_message_names_the_law_its_value_and_says_negative():
    """Before: "returned -7.5" (F_max times the law's value) and never "negative"."""
    comb = combination(eccentric=NegativeAtLowActivity())
    with pytest.raises(SimulationError) as err:
        simulate_ice(comb, comb.parameters("piglet"), 0.0615, SHORT, times=SHORT_TIMES,
                     backend="python")
    msg = str(err.value)
    assert ("eccentric sub-model 'negative-low-q': its law NegativeAtLowActivity.force "
            "returned -0.25 as the eccentric CE force F_CE/F_max, which is negative, at t = "
            in msg), msg
    q = float(msg.split("q = ")[1].split(")")[0])
    assert 0.0 < q <= 0.03, msg  # the state named is one where the law returns -0.25
    assert "-7.5" not in msg


def test_a_refused_submodel_is_named_with_its_reason():
    """Before: "no activation sub-model named 'misspelt' (available: ...)"."""
    sub = _zajac_with("derivative", "((sigma - x[0]) / p.tua,)")
    reg = build_registry([plugin("mb_refused", sub)])
    with pytest.raises(PluginError) as err:
        mb.combination("bad-derivative", "haeufle2014", "haeufle2014", registry=reg)
    msg = str(err.value)
    assert "no activation sub-model named 'bad-derivative': it was refused" in msg, msg
    assert "plugin 'mb_refused'" in msg and "reads p.tua" in msg and "q0, tau, beta" in msg


def test_an_unknown_name_mentions_the_plugins_that_did_not_load():
    def raising(register):
        raise RuntimeError("boom")

    mod = types.ModuleType("mb_raising")
    mod.register_submodels = hookimpl(raising)
    reg = build_registry([mod])
    with pytest.raises(PluginError) as err:
        reg.get("eccentric", "from-the-broken-plugin")
    msg = str(err.value)
    assert "(available: " in msg and "haeufle2014" in msg, msg
    assert "did not load" in msg and "plugin 'mb_raising'" in msg and "boom" in msg, msg


PLUGIN_SOURCE = '''
from musclebench import hookimpl
from musclebench_plugins.activation.zajac import Zajac


class Misspelt(Zajac):
    name = "misspelt"

    @staticmethod
    def derivative(x, sigma, l_ce, ce, p):
        return ((sigma - x[0]) / p.tua,)


@hookimpl
def register_submodels(register):
    register(Misspelt())
'''


def test_cli_names_the_reason_a_submodel_was_refused(tmp_path):
    site = tmp_path / "site"
    info = site / "misspelt_plugin-0.1.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: misspelt-plugin\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[musclebench.plugins]\nmisspelt = mb_misspelt\n")
    (site / "mb_misspelt.py").write_text(PLUGIN_SOURCE)
    proc = run_cli(["simulate", "--activation", "misspelt", "--l-mtc", "0.0615"],
                   env_extra={"PYTHONPATH": str(site)})
    assert proc.returncode == 2 and proc.stdout == "", proc
    assert "Traceback" not in proc.stderr
    err = [line for line in proc.stderr.splitlines() if line.startswith("musclebench: error")]
    assert len(err) == 1 and "it was refused" in err[0] and "reads p.tua" in err[0], proc.stderr


# -- 8. a plugin extends another plugin's preset for its own sub-model --------------------------
class PigletTuned(Zajac):
    name = "piglet-tuned"
    preset_values = {"piglet": {"tau": 0.04, "beta": 0.8}}


def test_a_plugin_adds_its_submodels_values_to_a_preset():
    """Before: ``preset_values`` did not exist, so --preset piglet started a third-party
    activation at its class defaults (tau = 0.025, beta = 0.5)."""
    reg = build_registry([plugin("mb_tuned", PigletTuned())])
    assert problems(reg, "mb_tuned") == ""
    flat = mb.combination("piglet-tuned", "haeufle2014", "haeufle2014",
                          registry=reg).parameters("piglet").flat()
    assert flat["activation.tau"] == 0.04 and flat["activation.beta"] == 0.8
    assert flat["activation.q0"] == 1e-4  # the class default, not in the preset's groups
    assert flat["ce.F_max"] == 30.0  # the owner's values are all kept
    assert reg.preset_extensions["piglet"]["activation:piglet-tuned"].plugin == "mb_tuned"
    # the built-in zajac keeps the owner's values
    zajac = mb.combination("zajac", "haeufle2014", "haeufle2014", registry=reg)
    assert zajac.parameters("piglet").flat()["activation.tau"] == 0.025


class SteepTanh(Exponential):
    name = "steep-tanh"
    preset_values = {"piglet": {"S_e": 3.0}, "elbow": {"F_e": 1.5}, "pigglet": {"S_e": 2.5}}


def test_a_plugin_cannot_change_the_owners_values_and_conflicts_name_both_plugins():
    reg = build_registry([plugin("mb_steep", SteepTanh())])
    msgs = [p.message for p in reg.problems if p.plugin == "mb_steep"]
    owner = reg.preset_providers["piglet"]
    clash = [m for m in msgs if "cannot change preset 'piglet'" in m]
    assert len(clash) == 1 and f"plugin {owner.plugin!r}" in clash[0] and "mb_steep" in clash[0]
    assert "eccentric.S_e = 3 (the preset has 2)" in clash[0], clash
    assert any("'pigglet', which no plugin registered" in m for m in msgs), msgs
    comb = mb.combination("zajac", "steep-tanh", "haeufle2014", registry=reg)
    assert comb.parameters("piglet").eccentric.S_e == 2.0  # the owner's value stays
    assert comb.parameters("elbow").eccentric.F_e == 1.5  # the same value as the owner's: fine
    assert "steep-tanh" in reg.names("eccentric")  # the sub-model itself is registered


def test_preset_values_out_of_bounds_or_unknown_are_refused_with_the_submodel():
    class OutOfBounds(Zajac):
        name = "oob-preset"
        preset_values = {"piglet": {"tau": 5.0}}

    class Unknown(Zajac):
        name = "unknown-preset-param"
        preset_values = {"piglet": {"tua": 0.02}}

    reg = build_registry([plugin("mb_pv", OutOfBounds(), Unknown())])
    msg = problems(reg, "mb_pv")
    assert "preset_values for 'piglet': activation.tau = 5.0 is above its upper bound" in msg
    assert "unknown parameter 'activation.tua'" in msg, msg
    assert not {"oob-preset", "unknown-preset-param"} & set(reg.names("activation"))


def test_model_parameters_flat_and_ice_states_are_documented():
    """The two public names the plugin guide relies on are described where the API is."""
    from musclebench.model.combination import ModelParameters
    from musclebench.simulate import ICEResult

    flat = ModelParameters.flat.__doc__
    assert "Returns" in flat and "activation.m" in flat
    assert "states" in ICEResult.__doc__ and "state_names" in ICEResult.__doc__
    api = (ROOT / "docs" / "plugins.md").read_text(encoding="utf-8")
    assert ".flat()" in api and ".states" in api
