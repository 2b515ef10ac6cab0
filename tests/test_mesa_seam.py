"""One seam to Mesa: no file but abm/core/mesa_compat.py touches a private name of Mesa's.

Mesa's private names are harvested at test time from the installed Mesa's source (every
``_name`` a Mesa class defines or sets on ``self``, and every module-level ``_name``). A use
is an attribute access ``x._name``, a ``getattr(x, "_name")``, a method or class attribute
``_name`` in a subclass of a Mesa class that defines it (an override), or
``from mesa... import _name``. A name our own code also defines for itself (ArrayCollector's
``self._agents``, say) counts as Mesa's only on ``self`` of a class whose Mesa bases define
it, since a scan of source cannot tell other receivers apart.
"""

from __future__ import annotations

import ast
import functools
import importlib
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import mesa

ROOT = Path(__file__).resolve().parents[1]
SCANNED = ("abm", "models", "analysis", "tests", "benchmarks", "examples", "scripts")
SEAM = Path("abm/core/mesa_compat.py")
MESA_ROOT = Path(mesa.__file__).parent


def _private(name: str) -> bool:
    return name.startswith("_") and not name.startswith("__")


def _defined(body: list[ast.stmt]) -> set[str]:
    """The ``_names`` a block of statements defines: functions, classes, assignments."""
    names = set()
    for st in body:
        if isinstance(st, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
            names.add(st.name)
        elif isinstance(st, ast.Assign):
            names.update(t.id for t in st.targets if isinstance(t, ast.Name))
        elif isinstance(st, ast.AnnAssign) and isinstance(st.target, ast.Name):
            names.add(st.target.id)
    return {n for n in names if _private(n)}


def _class_privates(node: ast.ClassDef) -> set[str]:
    """The ``_names`` a class defines: methods, class attributes and ``self._name``."""
    names = _defined(node.body)
    for sub in ast.walk(node):
        if isinstance(sub, ast.Attribute) and isinstance(sub.value, ast.Name):
            if sub.value.id in ("self", "cls") and _private(sub.attr):
                names.add(sub.attr)
    return names


def harvest_mesa() -> tuple[dict[str, set[str]], set[str]]:
    """({"mesa.module.Class": its private names}, every private name of Mesa's)."""
    by_class: dict[str, set[str]] = {}
    every: set[str] = set()
    for path in MESA_ROOT.rglob("*.py"):
        rel = path.relative_to(MESA_ROOT)
        if rel.parts[0] == "examples":
            continue
        parts = ["mesa", *rel.with_suffix("").parts]
        module = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        tree = ast.parse(path.read_text(encoding="utf-8"))
        every |= _defined(tree.body)
        for node in ast.walk(tree):
            if isinstance(node, ast.ClassDef):
                names = _class_privates(node)
                by_class[f"{module}.{node.name}"] = names
                every |= names
    return by_class, every


MESA_BY_CLASS, MESA_PRIVATE = harvest_mesa()


@dataclass
class Module:
    name: str
    path: Path
    tree: ast.Module
    imports: dict[str, str] = field(default_factory=dict)  # local name -> dotted target
    classes: dict[str, ast.ClassDef] = field(default_factory=dict)
    #: the module an old path stands for (``sys.modules[__name__] = new``: docs/layers.md)
    alias_of: str | None = None


def _parse(name: str, path: Path, source: str) -> Module:
    mod = Module(name, path, ast.parse(source))
    for node in ast.walk(mod.tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                if a.asname:
                    mod.imports[a.asname] = a.name
                else:
                    top = a.name.split(".")[0]
                    mod.imports[top] = top
        elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
            for a in node.names:
                mod.imports[a.asname or a.name] = f"{node.module}.{a.name}"
    mod.classes = {n.name: n for n in mod.tree.body if isinstance(n, ast.ClassDef)}
    for node in mod.tree.body:
        if (
            isinstance(node, ast.Assign)
            and ast.unparse(node.targets[0]) == "sys.modules[__name__]"
            and isinstance(node.value, ast.Name)
        ):
            mod.alias_of = mod.imports.get(node.value.id)
    return mod


def _mesa_object(dotted: str) -> object | None:
    parts = dotted.split(".")
    for k in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:k]))
        except ImportError:
            continue
        for attr in parts[k:]:
            obj = getattr(obj, attr, None)
        return obj
    return None


class Seam:
    """Our modules, parsed; which of their classes are Mesa's, and what names are our own."""

    def __init__(self, modules: Iterable[Module]) -> None:
        self.modules = {m.name: m for m in modules}
        self._mesa_names: dict[tuple[str, str], frozenset[str]] = {}
        own: set[str] = set()
        for mod in self.modules.values():
            if mod.path == SEAM:  # its mixin's names are Mesa's
                continue
            own |= _defined(mod.tree.body)
            for node in ast.walk(mod.tree):
                if isinstance(node, ast.ClassDef):
                    mesa_names = self.mesa_privates(mod, node)
                    own |= _class_privates(node) - mesa_names
        self.own = own

    def _bases_of(self, dotted: str, seen: frozenset[str]) -> frozenset[str]:
        """The Mesa private names defined by the class ``dotted`` and its bases."""
        if dotted.startswith("mesa.") or dotted == "mesa":
            cls = _mesa_object(dotted)
            names: set[str] = set()
            for c in getattr(cls, "__mro__", ()):
                names |= MESA_BY_CLASS.get(f"{c.__module__}.{c.__qualname__}", set())
            return frozenset(names)
        module, _, name = dotted.rpartition(".")
        mod = self.modules.get(module)
        if mod is None or dotted in seen:
            return frozenset()
        if mod.alias_of is not None:  # an old path: the module it stands for
            return self._bases_of(f"{mod.alias_of}.{name}", seen | {dotted})
        if name in mod.classes:
            return self.mesa_privates(mod, mod.classes[name], seen | {dotted})
        if name in mod.imports:  # re-exported
            return self._bases_of(mod.imports[name], seen | {dotted})
        return frozenset()

    def mesa_privates(
        self, mod: Module, node: ast.ClassDef, seen: frozenset[str] = frozenset()
    ) -> frozenset[str]:
        """Mesa's private names on the class ``node`` (empty unless it subclasses Mesa's)."""
        key = (mod.name, node.name)
        if key in self._mesa_names:
            return self._mesa_names[key]
        names: set[str] = set()
        for base in node.bases:
            try:
                dotted = ast.unparse(base)
            except Exception:  # pragma: no cover - every base expression unparses
                continue
            head, _, rest = dotted.partition(".")
            if head in mod.imports:
                dotted = mod.imports[head] + (f".{rest}" if rest else "")
            elif head in mod.classes:
                dotted = f"{mod.name}.{dotted}"
            names |= self._bases_of(dotted, seen)
        self._mesa_names[key] = frozenset(names)
        return self._mesa_names[key]

    def uses(self, mod: Module) -> Iterator[tuple[int, str]]:
        """(line, what) for each use of a Mesa private name in ``mod``."""
        yield from self._walk(mod, mod.tree, frozenset())

    def _walk(self, mod: Module, node: ast.AST, on_self: frozenset[str]) -> Iterator:
        if isinstance(node, ast.ClassDef):
            on_self = self.mesa_privates(mod, node)
            for st in node.body:
                names = []
                if isinstance(st, ast.FunctionDef | ast.AsyncFunctionDef):
                    names = [st.name]
                elif isinstance(st, ast.Assign):
                    names = [t.id for t in st.targets if isinstance(t, ast.Name)]
                for name in names:
                    if name in on_self:
                        yield st.lineno, f"{node.name}.{name} overrides Mesa's {name}"
        elif isinstance(node, ast.Attribute) and node.attr in MESA_PRIVATE:
            receiver = node.value
            is_self = (isinstance(receiver, ast.Name) and receiver.id in ("self", "cls")) or (
                isinstance(receiver, ast.Call)
                and isinstance(receiver.func, ast.Name)
                and receiver.func.id == "super"
            )
            if (node.attr in on_self) if is_self else (node.attr not in self.own):
                yield node.lineno, f"{ast.unparse(node)}"
        elif (
            isinstance(node, ast.Call)
            and isinstance(node.func, ast.Name)
            and node.func.id in ("getattr", "setattr", "hasattr", "delattr")
            and len(node.args) >= 2
            and isinstance(node.args[1], ast.Constant)
            and node.args[1].value in MESA_PRIVATE
            and node.args[1].value not in self.own
        ):
            yield node.lineno, ast.unparse(node)
        elif isinstance(node, ast.ImportFrom) and (node.module or "").split(".")[0] == "mesa":
            dotted = [*node.module.split("."), *(a.name for a in node.names)]
            if any(_private(part) for part in dotted):
                yield node.lineno, ast.unparse(node)
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name.split(".")[0] == "mesa" and any(map(_private, a.name.split("."))):
                    yield node.lineno, ast.unparse(node)
        for child in ast.iter_child_nodes(node):
            yield from self._walk(mod, child, on_self)


@functools.cache
def project_modules() -> tuple[Module, ...]:
    """Every scanned file, parsed (once per session); not those under a hidden folder,
    which git ignores or never holds (``benchmarks/.baseline/``: an earlier revision's tree,
    extracted by the benchmarks)."""
    modules = []
    for top in SCANNED:
        for path in sorted((ROOT / top).rglob("*.py")):
            rel = path.relative_to(ROOT)
            if any(part.startswith(".") for part in rel.parts):
                continue
            parts = list(rel.with_suffix("").parts)
            name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
            modules.append(_parse(name, rel, path.read_text(encoding="utf-8")))
    return tuple(modules)


def violations(seam: Seam, names: Iterable[str] | None = None) -> list[str]:
    wanted = seam.modules if names is None else names
    return [
        f"{seam.modules[n].path}:{line}: {what}"
        for n in wanted
        if seam.modules[n].path != SEAM
        for line, what in seam.uses(seam.modules[n])
    ]


def test_mesas_private_names_are_harvested_from_its_classes():
    # the privates the seam relies on are among them, each on its class
    assert {"_advance_time", "_default_schedule", "_event_list", "_wrapped_step", "_user_step",
            "_event_generators", "_simulator"} <= MESA_BY_CLASS["mesa.model.Model"]  # fmt: skip
    assert {"_agent_records", "_collection_steps"} <= MESA_BY_CLASS[
        "mesa.datacollection.DataCollector"
    ]
    assert {"_current_event", "_execution_count", "_paused"} <= MESA_BY_CLASS[
        "mesa.time.events.EventGenerator"
    ]
    assert "_scenario_defaults" in MESA_BY_CLASS["mesa.experimental.scenarios.scenario.Scenario"]
    for cls in ("mesa.agent.Agent", "mesa.agentset.AgentSet",
                "mesa.experimental.continuous_space.continuous_space.ContinuousSpace",
                "mesa.experimental.devs.simulator.Simulator"):  # fmt: skip
        assert MESA_BY_CLASS[cls], cls


PLANTED = """\
import mesa
from mesa.agentset import _HardKeyAgentSet
from abm.model import ScenarioModel


class Clock(ScenarioModel):
    def _advance_time(self, until):
        super()._advance_time(until)

    def step(self):
        self._grid = 1
        return len(self._event_list), self.model_thing._collection_steps


class Own:
    def __init__(self, model):
        self._agents = []
        self._grid = model.ours._agents


def peek(model):
    return getattr(model, "_default_schedule"), model._default_schedule._current_event
"""


def test_the_scan_finds_each_kind_of_use_and_spares_our_own_names():
    seam = Seam([*project_modules(), _parse("planted", Path("planted.py"), PLANTED)])
    assert violations(seam, ["planted"]) == [
        "planted.py:2: from mesa.agentset import _HardKeyAgentSet",
        "planted.py:7: Clock._advance_time overrides Mesa's _advance_time",
        "planted.py:8: super()._advance_time",
        "planted.py:12: self._event_list",
        "planted.py:12: self.model_thing._collection_steps",
        "planted.py:22: getattr(model, '_default_schedule')",
        "planted.py:22: model._default_schedule._current_event",
        "planted.py:22: model._default_schedule",
    ]


def test_no_file_but_the_seam_uses_a_mesa_private_name():
    seam = Seam(project_modules())
    assert "abm.core.mesa_compat" in seam.modules and len(seam.modules) > 100
    assert violations(seam) == []
    # the seam itself is scanned and does use them (the scan sees what it should)
    assert len(list(seam.uses(seam.modules["abm.core.mesa_compat"]))) >= 10
