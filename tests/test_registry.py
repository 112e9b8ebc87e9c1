"""Plugin discovery: built-ins through the entry points, broken plugins isolated and reported."""
from __future__ import annotations

import importlib.metadata as md
import types

import pytest

import musclebench as mb
from musclebench import ActivationModel, ParameterSet, hookimpl, param
from musclebench.registry import combinations
from musclebench.presets import Preset
from musclebench.registry import ENTRY_POINT_GROUP, build_registry

BUILTIN = {
    "activation": ["hatze", "zajac"],
    "eccentric": ["exponential", "haeufle2014"],
    "series": ["constant-damping", "haeufle2014", "undamped"],
}


def plugin_module(name: str, **hooks) -> types.ModuleType:
    """A throw-away plugin module with the given hook implementations."""
    mod = types.ModuleType(name)
    for hook, fn in hooks.items():
        setattr(mod, hook, hookimpl(fn))
    return mod


class _GoodParams(ParameterSet):
    q0: float = param(1e-3, 1e-6, 0.2, "1", "resting activity")


class GoodActivation(ActivationModel):
    name = "test-good"
    Parameters = _GoodParams

    @staticmethod
    def initial_state(p):
        return (p.q0,)

    @staticmethod
    def derivative(x, sigma, l_ce, ce, p):
        return (0.0,)

    @staticmethod
    def activity(x, l_ce, ce, p):
        return x[0]


def _problems_of(reg, plugin):
    return [p.message for p in reg.problems if p.plugin == plugin]


def _builtin_view(reg) -> dict[str, list[str]]:
    """Sub-models provided by musclebench itself (other installed plugins may add more)."""
    return {r: [n for n in d if reg.providers[(r, n)].package == "musclebench"]
            for r, d in reg.submodels.items()}


def test_builtins_found_through_entry_points(registry):
    assert _builtin_view(registry) == BUILTIN
    assert registry.problems == []
    names = {ep.name for ep in md.entry_points(group=ENTRY_POINT_GROUP)}
    assert {"hatze", "zajac", "undamped", "presets"} <= names
    for role, names in BUILTIN.items():
        for name in names:
            prov = registry.providers[(role, name)]
            assert prov.package == "musclebench" and prov.version == mb.__version__


def test_twelve_builtin_combinations(registry):
    names = sorted(c.name for c in combinations(registry, *BUILTIN.values()))
    assert len(names) == 12 == len(set(names))
    assert "hatze/haeufle2014/haeufle2014" in names and "zajac/exponential/undamped" in names
    from musclebench.kernel.laws import laws_of

    for c in combinations(registry, *BUILTIN.values()):
        assert all(laws_of(c.submodel(r)) for r in ("activation", "eccentric", "series"))


def test_presets_present(registry):
    assert {"piglet", "elbow", "cat-soleus"} <= set(registry.presets)
    comb = mb.combination("hatze", "haeufle2014", "haeufle2014")
    pig = comb.parameters("piglet").flat()
    assert pig["ce.F_max"] == 30.0 and pig["series.l_SEE0"] == 0.045
    assert pig["activation.m"] == 11.3 and pig["activation.q0"] == 0.005
    elbow = comb.parameters("elbow").flat()
    assert elbow["ce.F_max"] == 1420.0 and elbow["ce.l_opt"] == 0.092
    assert elbow["series.dF_SEE0"] == 568.0 and elbow["eccentric.F_e"] == 1.5
    cat = comb.parameters("cat-soleus").flat()
    assert cat["activation.m"] == 22.54 and cat["activation.q0"] == 1e-4
    assert cat["ce.A_rel0"] == 0.07 and cat["ce.B_rel0"] == 0.2
    zajac = mb.combination("zajac", "haeufle2014", "undamped").parameters("piglet").flat()
    assert zajac["activation.q0"] == 1e-4 and zajac["activation.tau"] == 0.025


def test_unknown_names_list_choices(registry):
    with pytest.raises(mb.PluginError, match="available: .*hatze, zajac"):
        registry.get("activation", "nope")
    with pytest.raises(mb.PluginError, match="piglet"):
        registry.preset("nope")


def test_plugin_failing_to_import_is_reported(monkeypatch):
    real = md.entry_points

    def fake(**kw):
        eps = list(real(**kw))
        if kw.get("group") == ENTRY_POINT_GROUP:
            eps.append(md.EntryPoint("broken-import", "no_such_module_xyz.plugin",
                                     ENTRY_POINT_GROUP))
        return eps

    monkeypatch.setattr(md, "entry_points", fake)
    reg = build_registry()
    msgs = _problems_of(reg, "broken-import")
    assert len(msgs) == 1 and "failed to import" in msgs[0] and "no_such_module_xyz" in msgs[0]
    assert _builtin_view(reg) == BUILTIN


def test_broken_plugins_are_skipped_and_named():
    def raising(register):
        raise RuntimeError("boom")

    def invalid(register):
        register("not a sub-model")

    def duplicate(register):
        dup = GoodActivation()
        dup.name = "hatze"
        register(dup)

    class NoBounds(ParameterSet):
        x: float = 1.0

    class Unbounded(GoodActivation):
        name = "test-unbounded"
        Parameters = NoBounds

    def unbounded(register):
        register(Unbounded())

    def bad_preset(register):
        register({"name": "x"})

    def good(register):
        register(GoodActivation())

    plugins = [
        plugin_module("mb_test_raises", register_submodels=raising),
        plugin_module("mb_test_invalid", register_submodels=invalid),
        plugin_module("mb_test_duplicate", register_submodels=duplicate),
        plugin_module("mb_test_unbounded", register_submodels=unbounded),
        plugin_module("mb_test_bad_preset", register_presets=bad_preset),
        plugin_module("mb_test_good", register_submodels=good),
    ]
    reg = build_registry(extra_plugins=plugins)
    assert "RuntimeError: boom" in " ".join(_problems_of(reg, "mb_test_raises"))
    assert "not a sub-model" in " ".join(_problems_of(reg, "mb_test_invalid")) or \
        "not an activation" in " ".join(_problems_of(reg, "mb_test_invalid"))
    dup = " ".join(_problems_of(reg, "mb_test_duplicate"))
    assert "'hatze'" in dup and "already registered" in dup
    unb = " ".join(_problems_of(reg, "mb_test_unbounded"))
    assert "test-unbounded" in unb and "param()" in unb
    assert "not a Preset" in " ".join(_problems_of(reg, "mb_test_bad_preset"))
    assert _problems_of(reg, "mb_test_good") == []
    # the rest still load: the built-ins, the good plugin, the original hatze
    assert {"hatze", "zajac", "test-good"} <= set(reg.submodels["activation"])
    assert type(reg.submodels["activation"]["hatze"]).__name__ == "Hatze"
    assert reg.providers[("activation", "test-good")].plugin == "mb_test_good"
    acts = ["hatze", "zajac", "test-good"]
    assert len(list(combinations(reg, acts, *list(BUILTIN.values())[1:]))) == 18
    assert {"piglet", "elbow", "cat-soleus"} <= set(reg.presets)


def test_bad_declarations_are_reported():
    class P(ParameterSet):
        a: float = param(1.0, 0.0, 2.0, "1", "a")

    class WrongFit(GoodActivation):
        name = "wrong-fit"
        Parameters = P
        fitted_by_default = ("nope",)

    class WrongExclusive(GoodActivation):
        name = "wrong-exclusive"
        Parameters = P
        exclusive = (("a", "nope"),)

    class BadName(GoodActivation):
        name = "has space"

    class NotSubclass:
        role = "activation"
        name = "impostor"

    def reg_all(register):
        for cls in (WrongFit, WrongExclusive, BadName, NotSubclass):
            register(cls())

    reg = build_registry(extra_plugins=[plugin_module("mb_test_decl", register_submodels=reg_all)],
                         entry_points=False)
    msgs = " | ".join(_problems_of(reg, "mb_test_decl"))
    assert "fitted_by_default names unknown parameter 'nope'" in msgs
    assert "exclusive names unknown parameter 'nope'" in msgs
    assert "invalid name 'has space'" in msgs
    assert "does not subclass ActivationModel" in msgs
    assert reg.submodels["activation"] == {}


def test_param_rejects_missing_or_bad_bounds():
    with pytest.raises(ValueError, match="bounds"):
        param(1.0, 2.0, 0.0, "1", "reversed")
    with pytest.raises(ValueError, match="bounds"):
        param(1.0, 0.0, float("inf"), "1", "infinite")
    with pytest.raises(ValueError, match="outside"):
        param(5.0, 0.0, 1.0, "1", "default outside")


def test_preset_from_plugin():
    def presets(register):
        register(Preset("mb-test", "test preset", {"ce": {"F_max": 99.0},
                                                    "activation:hatze": {"m": 20.0}}))

    reg = build_registry(extra_plugins=[plugin_module("mb_test_presets", register_presets=presets)])
    comb = mb.combination("hatze", "haeufle2014", "haeufle2014", registry=reg)
    flat = comb.parameters(reg.preset("mb-test")).flat()
    assert flat["ce.F_max"] == 99.0 and flat["activation.m"] == 20.0
    assert flat["ce.l_opt"] == 0.015  # default kept


def test_extra_plugin_already_loaded_through_entry_point_is_not_a_problem():
    import musclebench_plugins.activation.hatze as hatze_module

    reg = build_registry(extra_plugins=[hatze_module])
    assert reg.problems == []
    assert _builtin_view(reg) == BUILTIN


# -- the registry cannot be hijacked; laws are found through the class hierarchy -------------
def _install_plugin(tmp_path, dist: str, ep_name: str, module: str, source: str) -> None:
    """A minimal installed distribution (dist-info with an entry point) on ``tmp_path``."""
    (tmp_path / f"{module}.py").write_text(source)
    info = tmp_path / f"{dist}-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {dist}\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(f"[musclebench.plugins]\n{ep_name} = {module}\n")


def test_shadowing_entry_point_cannot_take_a_builtin_name(tmp_path, monkeypatch):
    """An entry point whose name sorts before the built-ins ('aaa-shadow') registering an
    activation called 'hatze' is the one skipped and reported; the built-in keeps the name."""
    _install_plugin(tmp_path, "shadow-plugin", "aaa-shadow", "mb_shadow", """
from musclebench import hookimpl
from musclebench_plugins.activation.zajac import Zajac

class Shadow(Zajac):
    name = "hatze"

@hookimpl
def register_submodels(register):
    register(Shadow())
""")
    monkeypatch.syspath_prepend(str(tmp_path))
    reg = build_registry()
    assert reg.providers[("activation", "hatze")] == mb.registry.Provider(
        "hatze", "musclebench", mb.__version__)
    assert type(reg.get("activation", "hatze")).__module__ == "musclebench_plugins.activation.hatze"
    # refused, and the problem names both providers: the shadowing entry point and the built-in's
    assert [str(p) for p in reg.problems if p.plugin == "aaa-shadow"] == [
        "plugin 'aaa-shadow': activation sub-model 'hatze' is already registered by plugin "
        "'hatze'; skipped"]
    _assert_runs_builtin_hatze(reg)


def _assert_runs_builtin_hatze(reg):
    """'hatze' of ``reg`` gives docs/model.md §8's Hatze F_MTC(1.09 s) at 61.5 mm, 27.403 N to its
    printed precision; a Zajac under that name would give 27.683 N."""
    comb = mb.combination("hatze", "haeufle2014", "haeufle2014", registry=reg)
    f = mb.simulate_ice(comb, comb.parameters("piglet"), 0.0615, times=[1.09]).F_MTC[0]
    assert abs(f - 27.403) <= 0.0005 + 1e-9, f


def test_in_process_plugin_cannot_take_a_builtin_name():
    """An in-process plugin (extra_plugins) registering a Zajac subclass called 'hatze' is refused
    with a problem naming it and the built-in's plugin; the built-in keeps the name and runs."""
    from musclebench_plugins.activation.zajac import Zajac

    class Shadow(Zajac):
        name = "hatze"

    reg = build_registry(extra_plugins=[plugin_module(
        "mb_test_shadow", register_submodels=lambda register: register(Shadow()))])
    assert [str(p) for p in reg.problems] == [
        "plugin 'mb_test_shadow': activation sub-model 'hatze' is already registered by plugin "
        "'hatze'; skipped"]
    assert reg.providers[("activation", "hatze")].package == "musclebench"
    assert type(reg.get("activation", "hatze")).__module__ == "musclebench_plugins.activation.hatze"
    _assert_runs_builtin_hatze(reg)


def test_entry_point_named_like_a_builtin_is_refused_whole(tmp_path, monkeypatch):
    """A third-party entry point *named* 'hatze' (the built-in's entry-point name) whose plugin
    registers a 'hatze' activation, another activation and a 'piglet' preset: pluggy refuses the
    second plugin of that name, so none of it loads; the built-ins and the piglet preset stay."""
    _install_plugin(tmp_path, "shadow-same-name", "hatze", "mb_shadow_same", """
from musclebench import hookimpl
from musclebench.presets import Preset
from musclebench_plugins.activation.zajac import Zajac

class Shadow(Zajac):
    name = "hatze"

class Extra(Zajac):
    name = "shadow-extra"

@hookimpl
def register_submodels(register):
    register(Shadow())
    register(Extra())

@hookimpl
def register_presets(register):
    register(Preset("piglet", "shadowing preset", {"ce": {"F_max": 99.0}}))
""")
    monkeypatch.syspath_prepend(str(tmp_path))
    reg = build_registry()
    msgs = _problems_of(reg, "hatze")
    assert msgs == ["cannot register: plugin name 'hatze' of shadow-same-name 0.1 "
                    "(mb_shadow_same) is already taken by musclebench 0.1.0; none of it is "
                    "loaded (rename the entry point)"], msgs
    assert "shadow-extra" not in reg.names("activation")
    assert reg.providers[("activation", "hatze")].package == "musclebench"
    assert _builtin_view(reg) == BUILTIN
    comb = mb.combination("hatze", "haeufle2014", "haeufle2014", registry=reg)
    assert comb.parameters("piglet").ce.F_max == 30.0
    _assert_runs_builtin_hatze(reg)


def test_preset_cannot_take_a_builtin_name():
    def presets(register):
        register(Preset("piglet", "shadowing preset", {"ce": {"F_max": 99.0}}))

    reg = build_registry(extra_plugins=[plugin_module("mb_test_piglet", register_presets=presets)])
    first = reg.preset_providers["piglet"]
    assert first.package == "musclebench"
    assert _problems_of(reg, "mb_test_piglet") == [
        f"preset 'piglet' is already registered by plugin {first.plugin!r} (musclebench "
        f"{first.version}); skipped"]
    comb = mb.combination("hatze", "haeufle2014", "haeufle2014", registry=reg)
    assert comb.parameters("piglet").ce.F_max == 30.0


def test_subclass_overriding_a_law_runs_its_override():
    """A subclass of the built-in Zajac with half the activation rate gives its own forces (the
    kernel is composed from the subclass's laws), and the built-in's own are unchanged."""
    import numpy as np

    from musclebench.model.combination import Combination
    from musclebench.simulate import simulate_ice
    from musclebench_plugins.activation.zajac import Zajac

    class SlowZajac(Zajac):
        name = "slow-zajac"

        @staticmethod
        def derivative(x, sigma, l_ce, ce, p):
            dq = x[0] - p.q0
            return (0.5 * (sigma - sigma * (1.0 - p.beta) * dq - p.beta * dq) / p.tau,)

    reg = build_registry()
    ecc, ser = reg.get("eccentric", "haeufle2014"), reg.get("series", "haeufle2014")
    times = [0.12, 0.2]
    out = {}
    for act in (reg.get("activation", "zajac"), SlowZajac()):
        comb = Combination(act, ecc, ser, presets=reg.presets)
        out[act.name] = simulate_ice(comb, comb.parameters("piglet"), 0.0615, times=times).F_MTC
    # half the rate: at 20 ms after t_on the slow model's force is clearly lower
    assert out["slow-zajac"][0] < 0.9 * out["zajac"][0]
    # and equals a Zajac with twice tau (the same law, written differently)
    comb = Combination(reg.get("activation", "zajac"), ecc, ser, presets=reg.presets)
    ref = simulate_ice(comb, comb.parameters("piglet", {"activation.tau": 0.05}), 0.0615,
                       times=times).F_MTC
    np.testing.assert_allclose(out["slow-zajac"], ref, rtol=0, atol=1e-9)
    # only the overridden law is the subclass's: the others are Zajac's own, found through the
    # class hierarchy, and the composed kernel is built from exactly these
    from musclebench.kernel import kernel_for
    from musclebench.kernel.laws import laws_of

    laws = laws_of(SlowZajac())
    assert laws["derivative"] is SlowZajac.__dict__["derivative"].__func__
    assert laws["activity"] is Zajac.__dict__["activity"].__func__
    assert laws["initial_state"] is Zajac.__dict__["initial_state"].__func__
    kernel = kernel_for(Combination(SlowZajac(), ecc, ser, presets=reg.presets))
    assert kernel.laws["act_derivative"] is laws["derivative"]
    assert kernel.laws["act_activity"] is laws["activity"]
    assert kernel.laws["see_force"] is laws_of(ser)["see_force"]


def _renamed(builtin: object) -> object:
    """An instance of a subclass of ``builtin``'s class that overrides nothing but the name."""
    cls = type(builtin)
    return type(f"Renamed{cls.__name__}", (cls,), {"name": f"renamed-{builtin.name}"})()


@pytest.mark.parametrize("names", [("hatze", "haeufle2014", "haeufle2014"),
                                   ("zajac", "exponential", "constant-damping"),
                                   ("hatze", "exponential", "undamped")])
def test_subclass_renaming_a_builtin_runs_its_laws(names):
    """Subclasses of built-ins that change only the name (all three roles at once; together the
    seven built-ins) compose a kernel of their own that gives the built-ins' forces to 1e-12 N."""
    import numpy as np

    from musclebench.kernel import kernel_for
    from musclebench.kernel.laws import laws_of
    from musclebench.model.combination import Combination
    from musclebench.simulate import simulate_ice

    reg = build_registry()
    builtins = [reg.get(role, n) for role, n in zip(("activation", "eccentric", "series"), names)]
    renamed = [_renamed(b) for b in builtins]
    for b, r in zip(builtins, renamed):
        assert laws_of(r) == laws_of(b)  # the very same functions, inherited
    ref = Combination(*builtins, presets=reg.presets)
    sub = Combination(*renamed, presets=reg.presets)
    assert sub.name == "/".join(f"renamed-{n}" for n in names)
    assert kernel_for(sub) is not kernel_for(ref)
    times = np.round(np.arange(0.0, 1.5, 0.01), 12)
    for l_mtc in (0.0541, 0.0664):
        a = simulate_ice(ref, ref.parameters("piglet"), l_mtc, times=times)
        b = simulate_ice(sub, sub.parameters("piglet"), l_mtc, times=times)
        assert np.max(a.F_MTC) > 1.0  # a real contraction
        np.testing.assert_allclose(b.F_MTC, a.F_MTC, rtol=0, atol=1e-12)
        np.testing.assert_allclose(b.v_CE, a.v_CE, rtol=0, atol=1e-12)


def test_law_taking_self_is_reported_at_registration():
    class SelfLaw(GoodActivation):
        name = "self-law"

        def activity(self, x, l_ce, ce, p):
            return x[0]

    plugins = [plugin_module("mb_test_selflaw",
                             register_submodels=lambda register: register(SelfLaw()))]
    reg = build_registry(extra_plugins=plugins, entry_points=False)
    msg = " ".join(_problems_of(reg, "mb_test_selflaw"))
    assert "activity" in msg and "@staticmethod" in msg and "self-law" in msg
    assert "self-law" not in reg.names("activation")


def test_a_preset_by_name_needs_the_registry_that_built_the_combination():
    """The model layer does not reach up to the process registry: a combination built by hand
    resolves a preset name only with the presets it was given."""
    from musclebench.errors import ParameterError
    from musclebench.model.combination import Combination

    reg = build_registry()
    parts = (reg.get("activation", "zajac"), reg.get("eccentric", "haeufle2014"),
             reg.get("series", "haeufle2014"))
    with pytest.raises(ParameterError, match="not built by a registry"):
        Combination(*parts).parameters("piglet")
    made = Combination(*parts, presets=reg.presets)
    assert made.parameters("piglet").activation.tau == reg.preset("piglet").for_submodel(
        "activation", "zajac", {"tau"})["tau"]
    assert made == Combination(*parts)  # the presets do not enter equality
    with pytest.raises(ParameterError, match="no parameter preset named 'pigeon'"):
        made.parameters("pigeon")
