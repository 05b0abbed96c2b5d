"""Tests of the plugin registries (README, "Writing a plugin") and ``swarmpc plugins``."""

from __future__ import annotations

import dataclasses
import importlib.metadata
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from swarmpc.cli import main
from swarmpc.framework.core import registry
from swarmpc.framework.core.errors import PluginError
from swarmpc.framework.core.protocols import Solver
from swarmpc.framework.core.registry import BUILTINS, PluginWarning, Registry

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[1]
TESTS = Path(__file__).resolve().parent
BUILTIN_NAMES = {
    "semi_decoupled",
    "double_integrator",
    "sphere",
    "cylinder",
    "hemisphere",
    "box",
    "wall",
    "pio",
    "cmpio",
    "apcmpio",
    "pso",
    "ipopt",
    "apcmpio+ipopt",
}


@dataclasses.dataclass(frozen=True)
class FakeDist:
    name: str
    version: str


@dataclasses.dataclass(frozen=True)
class FakeEntryPoint:
    """An entry point with a distribution (``importlib.metadata.EntryPoint`` sets ``dist``
    only through private API)."""

    name: str
    value: str
    group: str
    dist: FakeDist | None = None


def ep(
    name: str,
    value: str,
    group: str = "swarmpc.solvers",
    dist: str = "fakeplug",
    version: str = "1.2",
) -> FakeEntryPoint:
    return FakeEntryPoint(name, value, group, FakeDist(dist, version))


class _Found(list):
    """Fake entry points, with the groups ``entry_points`` was called for in ``calls``."""

    def __init__(self) -> None:
        super().__init__()
        self.calls: list[str] = []


@pytest.fixture
def eps(monkeypatch):
    """Isolated registries whose entry-point discovery sees only the returned list."""
    found = _Found()
    calls = found.calls

    def fake_entry_points(*, group: str):
        calls.append(group)
        return [e for e in found if e.group == group]

    monkeypatch.setattr(importlib.metadata, "entry_points", fake_entry_points)
    monkeypatch.syspath_prepend(str(TESTS))
    with registry.models.isolated(), registry.obstacles.isolated(), registry.solvers.isolated():
        for reg in (registry.models, registry.obstacles, registry.solvers):
            reg._reset_for_tests()
        yield found


# --- the built-in table ---------------------------------------------------------------------


def test_builtin_table_equals_pyproject_entry_points():
    with open(ROOT / "pyproject.toml", "rb") as f:
        tables = tomllib.load(f)["project"]["entry-points"]
    declared = {g: dict(t) for g, t in tables.items() if g.startswith("swarmpc.")}
    assert declared == {g: dict(t) for g, t in BUILTINS.items()}


def test_builtins_are_known_without_installed_metadata(eps):
    names = set(registry.models.names() + registry.obstacles.names() + registry.solvers.names())
    assert names == BUILTIN_NAMES
    rec = {r.name: r for r in registry.solvers.entries()}["apcmpio"]
    assert (rec.target, rec.origin) == ("swarmpc.solvers.pio_family:APCMPIO", "builtin")


def test_own_entry_points_are_the_builtins_not_duplicates(eps):
    for group, table in BUILTINS.items():
        eps.extend(ep(n, t, group, dist="swarmpc", version="0.1.0") for n, t in table.items())
    assert registry.solvers.names() == ["apcmpio", "apcmpio+ipopt", "cmpio", "ipopt", "pio", "pso"]
    assert all(r.conflict is None and r.origin == "builtin" for r in registry.solvers.entries())


def test_installed_registries_list_the_builtins():
    assert BUILTIN_NAMES <= set(
        registry.models.names() + registry.obstacles.names() + registry.solvers.names()
    )


# --- register / add_lazy --------------------------------------------------------------------


def test_register_uses_class_attribute_and_explicit_name(eps):
    import plugin_fixtures as pf

    assert registry.solvers.register()(pf.GoodSolver) is pf.GoodSolver
    registry.solvers.register("other_name")(pf.SloppySolver)
    assert registry.solvers.get("fixture_good") is pf.GoodSolver
    assert registry.solvers.get("other_name") is pf.SloppySolver
    assert "fixture_good" in registry.solvers and "fixture_sloppy" not in registry.solvers
    rec = {r.name: r for r in registry.solvers.entries()}["fixture_good"]
    assert rec.origin == "register() in module plugin_fixtures"
    assert rec.target == "plugin_fixtures:GoodSolver" and rec.loaded


def test_register_bare_decorator_and_obstacle_kind_attribute(eps):
    from swarmpc.framework.core.protocols import Obstacle

    @registry.solvers.register
    class Bare(Solver):
        name = "bare"

        def solve(self, problem, warm_start, rng):  # pragma: no cover
            raise NotImplementedError

    class Blob(Obstacle):  # abstract is fine for registration
        kind = "blob"

    registry.obstacles.register()(Blob)
    assert registry.solvers.get("bare") is Bare
    assert registry.obstacles.get("blob") is Blob


def test_register_rejects_wrong_base_and_missing_name(eps):
    import plugin_fixtures as pf

    with pytest.raises(PluginError, match="not a subclass of Solver"):
        registry.solvers.register()(pf.NotASolver)

    class Nameless(Solver):
        def solve(self, problem, warm_start, rng):  # pragma: no cover
            raise NotImplementedError

    with pytest.raises(PluginError, match="set the class attribute 'name'"):
        registry.solvers.register()(Nameless)


def test_register_is_idempotent_for_the_same_class(eps):
    import plugin_fixtures as pf

    registry.solvers.register()(pf.GoodSolver)
    registry.solvers.register()(pf.GoodSolver)
    assert registry.solvers.names().count("fixture_good") == 1


def test_add_lazy_imports_only_on_get(eps, monkeypatch):
    monkeypatch.delitem(sys.modules, "plugin_fixtures", raising=False)
    registry.solvers.add_lazy("lazy_good", "plugin_fixtures:GoodSolver", origin="my config")
    assert "lazy_good" in registry.solvers
    rec = {r.name: r for r in registry.solvers.entries()}["lazy_good"]
    assert (rec.origin, rec.loaded) == ("my config", False)
    assert "plugin_fixtures" not in sys.modules
    cls = registry.solvers.get("lazy_good")
    assert cls is sys.modules["plugin_fixtures"].GoodSolver
    assert registry.solvers.get("lazy_good") is cls  # cached
    assert {r.name: r for r in registry.solvers.entries()}["lazy_good"].loaded


def test_lazy_module_registering_its_own_class_is_not_a_duplicate(eps, monkeypatch):
    monkeypatch.delitem(sys.modules, "plugin_fixtures_selfreg", raising=False)
    registry.solvers.add_lazy("selfreg", "plugin_fixtures_selfreg:Made", origin="builtin")
    cls = registry.solvers.get("selfreg")
    assert cls is sys.modules["plugin_fixtures_selfreg"].Made


def test_add_lazy_rejects_a_malformed_target(eps):
    with pytest.raises(PluginError, match="package.module:ClassName"):
        registry.solvers.add_lazy("x", "plugin_fixtures.GoodSolver")


# --- unknown names and duplicates -----------------------------------------------------------


def test_unknown_name_lists_known_names_and_suggests(eps):
    with pytest.raises(PluginError) as exc:
        registry.solvers.get("apcmpoi")
    assert str(exc.value) == (
        "unknown solver 'apcmpoi'; known: apcmpio, apcmpio+ipopt, cmpio, ipopt, pio, pso; "
        "did you mean 'apcmpio'?"
    )
    with pytest.raises(PluginError, match="did you mean 'sphere'"):
        registry.obstacles.get("Sphere")
    with pytest.raises(PluginError) as exc:
        registry.models.get("quadrotor")
    assert str(exc.value) == "unknown model 'quadrotor'; known: double_integrator, semi_decoupled"
    assert isinstance(exc.value, LookupError)


def test_register_duplicate_name_names_both_origins(eps):
    import plugin_fixtures as pf

    with pytest.raises(PluginError) as exc:
        registry.solvers.register("pso")(pf.GoodSolver)
    msg = str(exc.value)
    assert "swarmpc.solvers.pso:PSO (builtin)" in msg
    assert "plugin_fixtures:GoodSolver (register() in module plugin_fixtures)" in msg

    registry.solvers.add_lazy("mine", "plugin_fixtures:SloppySolver", origin="scenario file")
    with pytest.raises(PluginError, match=r"\(scenario file\).*\(register\(\) in module"):
        registry.solvers.register("mine")(pf.GoodSolver)
    with pytest.raises(PluginError, match=r"\(scenario file\).*\(elsewhere\)"):
        registry.solvers.add_lazy("mine", "plugin_fixtures:GoodSolver", origin="elsewhere")


def test_entry_point_duplicate_raises_on_lookup_naming_both(eps):
    eps.append(ep("pso", "plugin_fixtures:GoodSolver", dist="otherdist", version="2.0"))
    eps.append(ep("twin", "plugin_fixtures:GoodSolver", dist="dist_a", version="1"))
    eps.append(ep("twin", "plugin_fixtures:SloppySolver", dist="dist_b", version="3"))
    with pytest.raises(PluginError) as exc:
        registry.solvers.get("pso")
    assert "swarmpc.solvers.pso:PSO (builtin)" in str(exc.value)
    assert "plugin_fixtures:GoodSolver (entry point (otherdist 2.0))" in str(exc.value)
    with pytest.raises(PluginError, match=r"\(dist_a 1\).*\(dist_b 3\)"):
        registry.solvers.get("twin")
    conflicts = {r.name for r in registry.solvers.entries() if r.conflict}
    assert conflicts == {"pso", "twin"}
    assert "apcmpio" in registry.solvers  # other names unaffected


# --- entry-point discovery ------------------------------------------------------------------


def test_entry_points_discovered_once_and_loaded_lazily(eps, monkeypatch):
    monkeypatch.delitem(sys.modules, "plugin_fixtures", raising=False)
    eps.append(ep("third_party", "plugin_fixtures:GoodSolver"))
    eps.append(ep("integrator", "plugin_fixtures:IntegratorModel", group="swarmpc.models"))
    assert "third_party" in registry.solvers
    assert registry.solvers.names() == [
        "apcmpio",
        "apcmpio+ipopt",
        "cmpio",
        "ipopt",
        "pio",
        "pso",
        "third_party",
    ]
    rec = {r.name: r for r in registry.solvers.entries()}["third_party"]
    assert (rec.origin, rec.target, rec.loaded) == (
        "entry point (fakeplug 1.2)",
        "plugin_fixtures:GoodSolver",
        False,
    )
    assert "plugin_fixtures" not in sys.modules  # discovery imports nothing
    cls = registry.solvers.get("third_party")
    assert cls.__name__ == "GoodSolver" and issubclass(cls, Solver)
    assert registry.models.get("integrator").__name__ == "IntegratorModel"
    registry.solvers.names()
    registry.solvers.get("third_party")
    assert eps.calls.count("swarmpc.solvers") == 1
    assert eps.calls.count("swarmpc.models") == 1


def test_real_entry_point_objects_are_accepted(eps):
    eps.append(
        importlib.metadata.EntryPoint(
            name="real_ep", value="plugin_fixtures:GoodSolver", group="swarmpc.solvers"
        )
    )
    assert registry.solvers.get("real_ep").__name__ == "GoodSolver"
    assert {r.name: r for r in registry.solvers.entries()}["real_ep"].origin.startswith(
        "entry point ("
    )


@pytest.mark.parametrize(
    ("value", "error"),
    [
        ("plugin_fixtures:NotASolver", "not a subclass of swarmpc.framework.core.protocols.Solver"),
        ("plugin_fixtures:not_a_class", "is 42, not a subclass"),
        ("plugin_fixtures_no_such_module:Solver", "ModuleNotFoundError"),
        ("plugin_fixtures:Missing", "AttributeError"),
    ],
)
def test_broken_plugin_is_warned_about_and_skipped(eps, value, error):
    eps.append(ep("broken", value, dist="brokendist", version="0.3"))
    eps.append(ep("fine", "plugin_fixtures:GoodSolver"))
    assert "broken" in registry.solvers.names()
    with pytest.warns(PluginWarning) as rec, pytest.raises(PluginError, match="broken"):
        registry.solvers.get("broken")
    text = str(rec[0].message)
    assert "'broken'" in text and "brokendist 0.3" in text and error in text
    assert "broken" not in registry.solvers.names()
    assert "broken" not in registry.solvers
    with pytest.raises(PluginError, match="'broken' was skipped because it failed to load"):
        registry.solvers.get("broken")
    assert registry.solvers.get("fine").__name__ == "GoodSolver"


def test_malformed_entry_point_value_is_warned_about_at_discovery(eps):
    eps.append(ep("nocolon", "plugin_fixtures", dist="weird"))
    with pytest.warns(PluginWarning, match=r"'nocolon' of distribution 'weird'.*malformed"):
        names = registry.solvers.names()
    assert "nocolon" not in names


def test_entry_point_extras_are_ignored(eps):
    eps.append(ep("with_extras", "plugin_fixtures:GoodSolver [fast]"))
    assert registry.solvers.get("with_extras").__name__ == "GoodSolver"


# --- isolation ------------------------------------------------------------------------------


def test_isolated_undoes_changes_and_reset_restores_builtins():
    before = registry.solvers.names()
    with registry.solvers.isolated():
        registry.solvers.add_lazy("temp", "plugin_fixtures:GoodSolver", origin="test")
        assert "temp" in registry.solvers
    assert registry.solvers.names() == before

    reg = Registry("solver", "swarmpc.nothing_here", Solver, builtins={"a": "m:A"})
    reg.add_lazy("b", "m:B")
    reg._reset_for_tests()
    assert reg.names() == ["a"]


# --- light import and the CLI ---------------------------------------------------------------


def test_registry_import_and_listing_stay_light():
    code = textwrap.dedent(
        """
        import sys
        import swarmpc
        import swarmpc.framework.core.registry as r
        for reg in (r.models, r.obstacles, r.solvers):
            reg.names(); reg.entries(); "x" in reg
        from swarmpc.cli import main
        assert main(["plugins"]) == 0
        heavy = [m for m in ("casadi", "fcl", "numba", "matplotlib") if m in sys.modules]
        assert not heavy, heavy
        plugins = [m for m in sys.modules if m.startswith(("swarmpc.solvers.",
                   "swarmpc.obstacles.", "swarmpc.models."))]
        assert not plugins, plugins
        """
    )
    proc = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 0, proc.stderr


def test_cli_plugins_lists_every_builtin(capsys):
    assert main(["plugins"]) == 0
    out = capsys.readouterr().out
    lines = out.splitlines()
    for name in BUILTIN_NAMES:
        assert any(line.split()[:1] == [name] for line in lines), name
    assert "swarmpc.solvers.ipopt:IpoptSolver" in out
    assert lines[0].startswith("models") and any(line.startswith("solvers") for line in lines)
    # aligned columns: every target starts in the same column
    rows = [line for line in lines if line.startswith("  ") and ":" in line]
    starts = {line.index("swarmpc.") for line in rows if "swarmpc." in line}
    assert len(starts) == 1


def test_cli_plugins_shows_entry_point_plugins_and_conflicts(eps, capsys):
    eps.append(ep("third_party", "plugin_fixtures:GoodSolver"))
    eps.append(ep("pso", "plugin_fixtures:SloppySolver", dist="clash"))
    assert main(["plugins"]) == 0
    out = capsys.readouterr().out
    assert "third_party" in out and "entry point (fakeplug 1.2)" in out
    assert "conflict:" in out and "clash" in out
