"""Architecture tests: the package's layering rules, checked by static analysis of src/jacserve.

Every ``.py`` file under ``src/jacserve`` is parsed with :mod:`ast` (nothing is imported, except in the
two subprocess tests). The layers are the folders of the package::

    core -> model -> kinematics -> analysis -> verify -> present
    -> robot.py (the facade) -> usecases/ (what the front ends call) -> cli/, service/, view/, testing/
    (the front ends; testing/ is the pytest plugin)
    __init__.py, _compat.py, __main__.py (entry points)

and, beside that stack, native/ (the independent reimplementation): it imports core/ only, and only
verify/ and the layers above it import it (:data:`NATIVE_IMPORTERS`).

Each test checks one rule and, when it fails, lists every offending module, line or function, so
that the message alone says what to fix.
"""

from __future__ import annotations

import ast
import importlib.util
import itertools
import json
import os
import re
import subprocess
import sys
from collections import defaultdict
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from functools import cache
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
SRC = REPO / "src"
PACKAGE = "jacserve"
PACKAGE_DIR = SRC / PACKAGE


# --------------------------------------------------------------------------------------------------
# The module table and the import resolver
# --------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Module:
    """One parsed module of the package."""

    name: str  # dotted name: "jacserve.native.chain", "jacserve.native" for native/__init__.py
    path: Path  # the file
    is_package: bool  # an __init__.py
    tree: ast.Module

    @property
    def package(self) -> str:
        """The package relative imports start from (the module itself for an ``__init__``)."""
        return self.name if self.is_package else self.name.rpartition(".")[0]

    @property
    def rel(self) -> str:
        """The path relative to the repository root, for messages."""
        return self.path.relative_to(REPO).as_posix()


@dataclass(frozen=True)
class Import:
    """One import found in a module, resolved to the absolute name of the module it loads."""

    importer: Module
    lineno: int
    target: str  # absolute module name, old flat names already mapped by jacserve._compat.MOVED
    written: str  # the statement as written, for messages
    name: str | None  # for ``from X import name``: the name imported (None for ``import X``)
    submodule: bool  # ``from pkg import name`` loads the submodule ``pkg.name`` (target is that module)
    module_level: bool  # runs when the module is imported: not in a function, not under TYPE_CHECKING
    type_checking: bool  # under ``if TYPE_CHECKING:``

    @property
    def where(self) -> str:
        """``path:line`` of the import."""
        return f"{self.importer.rel}:{self.lineno}"

    def describe(self) -> str:
        """``path:line: statement`` for messages."""
        return f"{self.where}: {self.written}"


def module_name(path: Path) -> str:
    """The dotted module name of a file under ``src/``: ``jacserve/core/__init__.py`` -> ``jacserve.core``."""
    parts = list(path.relative_to(SRC).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


@cache
def modules() -> dict[str, Module]:
    """Every module of the package, parsed, by dotted name (fails the test on a file that does not parse)."""
    found: dict[str, Module] = {}
    errors = []
    for path in sorted(PACKAGE_DIR.rglob("*.py")):
        if "__pycache__" in path.parts:
            continue
        try:
            tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        except SyntaxError as exc:
            errors.append(f"{path.relative_to(REPO)}:{exc.lineno}: {exc.msg}")
            continue
        name = module_name(path)
        found[name] = Module(name, path, path.name == "__init__.py", tree)
    assert not errors, "cannot parse:\n  " + "\n  ".join(errors)
    return found


def module_constant(module: str, variable: str) -> dict[str, str]:
    """The literal dict assigned to ``variable`` at the top of ``module`` (read, not imported); {} if none."""
    found = modules().get(module)
    for node in found.tree.body if found else ():
        target = node.target if isinstance(node, ast.AnnAssign) else None
        if isinstance(node, ast.Assign) and len(node.targets) == 1:
            target = node.targets[0]
        if isinstance(target, ast.Name) and target.id == variable and node.value is not None:
            return dict(ast.literal_eval(node.value))
    return {}


@cache
def moved_names() -> dict[str, str]:
    """``jacserve._compat.MOVED``: old flat module name -> the layered module holding it now."""
    return module_constant(f"{PACKAGE}._compat", "MOVED")


@cache
def lazy_robot_names() -> frozenset[str]:
    """The names ``jacserve/__init__.py`` serves from jacserve.robot on first use (its ``_LAZY``)."""
    return frozenset(k for k, v in module_constant(PACKAGE, "_LAZY").items() if v == "robot")


def canonical(name: str) -> str:
    """Map an old flat name (``jacserve.fast``, ``jacserve.fast.x``) to the module now holding it."""
    for old, new in moved_names().items():
        if name == old or name.startswith(old + "."):
            return new + name[len(old) :]
    return name


@cache
def extension_modules() -> frozenset[str]:
    """jacserve's C extension modules, named after their sources (``kinematics/_singlecall.c``)."""
    return frozenset(
        ".".join((PACKAGE, *path.relative_to(PACKAGE_DIR).with_suffix("").parts))
        for path in PACKAGE_DIR.rglob("*.c")
    )


def is_module(name: str) -> bool:
    """Whether ``name`` is a module or package of jacserve (directly, or as an old name via _compat)."""
    return name in modules() or canonical(name) in modules() or name in extension_modules()


def is_private(name: str) -> bool:
    """``_name`` or ``__name`` (private), but not ``__dunder__``."""
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def resolve_from(module: Module, node: ast.ImportFrom) -> list[tuple[str, str, bool]]:
    """Resolve ``from X import a, b`` in ``module`` to ``[(absolute module loaded, name, submodule?), ...]``.

    Relative imports are resolved from the module's own package: in ``jacserve/native/chain.py``,
    ``from ..core.errors import X`` is ``jacserve.core.errors``. ``from pkg import x`` loads the
    submodule ``pkg.x`` when a file or package ``x`` exists there (or ``pkg.x`` is an old name that
    ``_compat`` maps), and otherwise imports the name ``x`` from ``pkg/__init__.py`` (target ``pkg``).
    """
    if node.level:
        parts = module.package.split(".")
        drop = node.level - 1
        assert drop < len(parts), f"{module.rel}:{node.lineno}: relative import beyond the top-level package"
        base = ".".join(parts[: len(parts) - drop] + ([node.module] if node.module else []))
    else:
        base = node.module or ""
    resolved = []
    for alias in node.names:
        submodule = f"{base}.{alias.name}"
        if alias.name != "*" and base.split(".")[0] == PACKAGE and is_module(submodule):
            resolved.append((canonical(submodule), alias.name, True))
        else:
            resolved.append((canonical(base), alias.name, False))
    return resolved


def _is_type_checking(test: ast.expr) -> bool:
    """``TYPE_CHECKING`` or ``typing.TYPE_CHECKING``."""
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _importlib_target(module: Module, call: ast.Call) -> str | None:
    """The module of ``importlib.import_module("literal"[, __name__ | __package__])``, if literal."""
    func = call.func
    called = func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", None)
    if called not in {"import_module", "__import__"} or not call.args:
        return None
    first = call.args[0]
    if not (isinstance(first, ast.Constant) and isinstance(first.value, str)):
        return None
    if not first.value.startswith("."):
        return first.value
    anchor = call.args[1] if len(call.args) > 1 else None
    if isinstance(anchor, ast.Name) and anchor.id in {"__name__", "__package__"}:
        package = module.name if anchor.id == "__name__" else module.package
        return importlib.util.resolve_name(first.value, package)
    return None


class _ImportCollector(ast.NodeVisitor):
    """Collects every import of one module, noting whether it is in a function or under TYPE_CHECKING."""

    def __init__(self, module: Module) -> None:
        self.module = module
        self.imports: list[Import] = []
        self._functions = 0
        self._type_checking = 0

    def _add(self, node: ast.stmt | ast.expr, target: str, name: str | None, submodule: bool = False) -> None:
        written = ast.unparse(node)
        self.imports.append(
            Import(
                importer=self.module,
                lineno=node.lineno,
                target=target,
                written=written if len(written) <= 100 else written[:97] + "...",
                name=name,
                submodule=submodule,
                module_level=self._functions == 0 and self._type_checking == 0,
                type_checking=self._type_checking > 0,
            )
        )

    def visit_FunctionDef(self, node: ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda) -> None:
        self._functions += 1
        self.generic_visit(node)
        self._functions -= 1

    def visit_AsyncFunctionDef(self, node: ast.AsyncFunctionDef) -> None:
        self.visit_FunctionDef(node)

    def visit_Lambda(self, node: ast.Lambda) -> None:
        self.visit_FunctionDef(node)

    def visit_If(self, node: ast.If) -> None:
        if not _is_type_checking(node.test):
            self.generic_visit(node)
            return
        self._type_checking += 1
        for stmt in node.body:
            self.visit(stmt)
        self._type_checking -= 1
        for stmt in node.orelse:
            self.visit(stmt)

    def visit_Import(self, node: ast.Import) -> None:
        for alias in node.names:
            self._add(node, canonical(alias.name), None)

    def visit_ImportFrom(self, node: ast.ImportFrom) -> None:
        for target, name, submodule in resolve_from(self.module, node):
            self._add(node, target, name, submodule)

    def visit_Call(self, node: ast.Call) -> None:
        target = _importlib_target(self.module, node)
        if target is not None:
            self._add(node, canonical(target), None)
        self.generic_visit(node)


@cache
def imports_of(name: str) -> tuple[Import, ...]:
    """Every import in module ``name``: module level, in functions, under TYPE_CHECKING, via importlib."""
    collector = _ImportCollector(modules()[name])
    collector.visit(modules()[name].tree)
    return tuple(collector.imports)


def all_imports() -> Iterator[Import]:
    """Every import of every module of the package."""
    for name in modules():
        yield from imports_of(name)


def internal(imports: Iterable[Import]) -> list[Import]:
    """The imports of jacserve modules."""
    return [i for i in imports if i.target.split(".")[0] == PACKAGE]


# --------------------------------------------------------------------------------------------------
# Layers
# --------------------------------------------------------------------------------------------------

LIBRARY_PACKAGES = ("core", "model", "native", "kinematics", "analysis", "verify", "present")
FACADE = ("robot", "usecases")  # jacserve/robot.py, then jacserve/usecases/ above it
FRONT_ENDS = ("cli", "service", "view", "testing")  # view: `jacserve view`; testing: the pytest plugin
ENTRY_POINTS = ("__init__", "_compat", "__main__")
LIBRARY = (*LIBRARY_PACKAGES, *FACADE)
ALL_LAYERS = (*LIBRARY, *FRONT_ENDS, *ENTRY_POINTS)

#: Layer -> the jacserve layers its modules may import (its own included).
ALLOWED: dict[str, frozenset[str]] = {
    "core": frozenset({"core"}),
    "model": frozenset({"core", "model"}),
    "native": frozenset({"core", "native"}),
    "kinematics": frozenset({"core", "model", "kinematics"}),
    "analysis": frozenset({"core", "model", "kinematics", "analysis"}),
    "verify": frozenset({"core", "model", "kinematics", "native", "analysis", "verify"}),
    "present": frozenset({"core", "model", "kinematics", "native", "analysis", "verify", "present"}),
    "robot": frozenset({*LIBRARY_PACKAGES, "robot"}),
    "usecases": frozenset(LIBRARY),
    "cli": frozenset(ALL_LAYERS) - {"service", "view", "testing"},
    "service": frozenset(ALL_LAYERS) - {"cli", "view", "testing"},
    "view": frozenset(ALL_LAYERS) - {"cli", "service", "testing"},
    "testing": frozenset(ALL_LAYERS) - {"cli", "service", "view"},
    "__init__": frozenset(ALL_LAYERS),
    "_compat": frozenset(ALL_LAYERS),
    "__main__": frozenset(ALL_LAYERS),
}
#: Single modules a layer may import although their layer is not allowed to it.
ALLOWED_MODULES: dict[str, frozenset[str]] = {
    # `jacserve serve` and `jacserve view`: their argument parsers and runners
    "cli": frozenset({f"{PACKAGE}.service.server", f"{PACKAGE}.view.server"}),
}

#: Layers that never import Pinocchio (the native path must not check itself).
NO_PINOCCHIO = ("core", "model", "native")
#: The layers that may import native/: itself, verify/ (the cross-checks) and every layer above verify/.
#: The native reimplementation is the independent check of the Pinocchio path, so the layers that
#: compute the answers (kinematics/, analysis/) never use it, and it uses neither them nor Pinocchio.
NATIVE_IMPORTERS = ("native", "verify", "present", *FACADE, *FRONT_ENDS, *ENTRY_POINTS)
#: Modules that may import the Robot facade (jacserve.robot).
MAY_IMPORT_ROBOT = ("robot", "usecases", "__init__", "_compat", *FRONT_ENDS)


def layer_of(name: str) -> str | None:
    """The layer of a jacserve module name (``jacserve.kinematics.fast`` -> ``kinematics``); None if none."""
    parts = name.split(".")
    if parts[0] != PACKAGE:
        return None
    if len(parts) == 1:
        return "__init__"
    return parts[1] if parts[1] in ALL_LAYERS else None


#: Nodes of the layer graph: one per layer.
GRAPH_NODE: dict[str, str] = {}


def graph_node(name: str) -> str:
    """The node of a module in the layer graph."""
    layer = layer_of(name) or name
    return GRAPH_NODE.get(layer, layer)


# --------------------------------------------------------------------------------------------------
# Graphs
# --------------------------------------------------------------------------------------------------


def module_graph() -> dict[str, dict[str, Import]]:
    """Module -> {imported jacserve module: first such import}, for imports run when the module loads.

    Only module-level imports count (not those in functions nor under ``if TYPE_CHECKING:``); an
    import of ``jacserve.a.b`` is an edge to ``jacserve.a.b`` itself. Self-edges are left out.
    """
    graph: dict[str, dict[str, Import]] = {name: {} for name in modules()}
    for imp in internal(all_imports()):
        if imp.module_level and imp.target in modules() and imp.target != imp.importer.name:
            graph[imp.importer.name].setdefault(imp.target, imp)
    return graph


def layer_graph() -> dict[str, dict[str, list[Import]]]:
    """Layer -> {imported layer: [every import making that edge]}, over all imports (functions too)."""
    graph: dict[str, dict[str, list[Import]]] = defaultdict(lambda: defaultdict(list))
    for imp in internal(all_imports()):
        source, target = graph_node(imp.importer.name), graph_node(imp.target)
        if source != target:
            graph[source][target].append(imp)
    return graph


def strongly_connected(graph: dict[str, Iterable[str]]) -> list[list[str]]:
    """Tarjan's strongly connected components of more than one node, each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    components: list[list[str]] = []
    sys.setrecursionlimit(max(sys.getrecursionlimit(), 10_000))

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for succ in graph.get(node, ()):
            if succ not in index:
                visit(succ)
                low[node] = min(low[node], low[succ])
            elif succ in on_stack:
                low[node] = min(low[node], index[succ])
        if low[node] == index[node]:
            component = []
            while True:
                member = stack.pop()
                on_stack.discard(member)
                component.append(member)
                if member == node:
                    break
            if len(component) > 1:
                components.append(sorted(component))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return components


def shortest_cycle(graph: dict[str, Iterable[str]], start: str) -> list[str]:
    """The shortest cycle through ``start`` (breadth first), as ``[start, ..., start]``; [] if none."""
    previous: dict[str, str] = {}
    frontier = [start]
    while frontier:
        following = []
        for node in frontier:
            for succ in sorted(graph.get(node, ())):
                if succ == start:
                    path = [node]
                    while path[-1] != start:
                        path.append(previous[path[-1]])
                    return [*reversed(path), start]
                if succ not in previous:
                    previous[succ] = node
                    following.append(succ)
        frontier = following
    return []


def cycles_through(graph: dict[str, Iterable[str]], component: list[str]) -> list[list[str]]:
    """Every mutual import (``a -> b -> a``) and the shortest cycle through each node of a component.

    Each cycle is given once, whatever node it was found from.
    """
    inside = set(component)
    sub = {node: [s for s in graph.get(node, ()) if s in inside] for node in component}
    mutual = [[a, b, a] for a in component for b in sub[a] if a < b and a in sub[b]]
    seen, cycles = set(), []
    for cycle in mutual + [shortest_cycle(sub, node) for node in component]:
        key = frozenset(itertools.pairwise(cycle))
        if cycle and key not in seen:
            seen.add(key)
            cycles.append(cycle)
    return cycles


# --------------------------------------------------------------------------------------------------
# Small AST helpers
# --------------------------------------------------------------------------------------------------


def dotted(node: ast.expr) -> str | None:
    """``a.b.c`` for an attribute chain rooted at a name (``np.linalg.norm``); None otherwise."""
    parts = []
    while isinstance(node, ast.Attribute):
        parts.append(node.attr)
        node = node.value
    if not isinstance(node, ast.Name):
        return None
    parts.append(node.id)
    return ".".join(reversed(parts))


def functions(tree: ast.AST) -> Iterator[tuple[str, ast.FunctionDef | ast.AsyncFunctionDef]]:
    """Every function and method, nested ones included, with its qualified name (``Robot.jacobian``)."""

    def walk(node: ast.AST, prefix: str) -> Iterator[tuple[str, ast.FunctionDef | ast.AsyncFunctionDef]]:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef):
                qualname = f"{prefix}{child.name}"
                yield qualname, child
                yield from walk(child, f"{qualname}.<locals>.")
            elif isinstance(child, ast.ClassDef):
                yield from walk(child, f"{prefix}{child.name}.")
            else:
                yield from walk(child, prefix)

    yield from walk(tree, "")


def report(title: str, lines: Iterable[str]) -> str:
    """A failure message: the rule, then one offender a line (duplicates dropped, order kept)."""
    lines = list(dict.fromkeys(lines))
    return f"{title} ({len(lines)}):\n  " + "\n  ".join(lines)


# --------------------------------------------------------------------------------------------------
# The analysis itself is not vacuous
# --------------------------------------------------------------------------------------------------


def test_the_analysis_sees_the_package():
    """The module table, the resolver and the graph builder find what is really there."""
    table = modules()
    assert len(table) > 40, f"only {len(table)} modules found under {PACKAGE_DIR}"
    for name in (PACKAGE, f"{PACKAGE}.core.errors", f"{PACKAGE}.native.chain", f"{PACKAGE}.robot"):
        assert name in table, f"{name} not found"
    assert table[f"{PACKAGE}.native"].is_package and table[f"{PACKAGE}.native"].package == f"{PACKAGE}.native"
    assert table[f"{PACKAGE}.native.chain"].package == f"{PACKAGE}.native"

    chain = internal(imports_of(f"{PACKAGE}.native.chain"))
    assert any(i.target == f"{PACKAGE}.core.errors" and i.module_level for i in chain), [
        i.describe() for i in chain
    ]

    # `from . import x`: the submodule when it exists, else a name from the package's __init__.
    fast = modules()[f"{PACKAGE}.kinematics.fast"]
    (sub,) = resolve_from(fast, ast.parse("from . import jacobian").body[0])
    assert sub == (f"{PACKAGE}.kinematics.jacobian", "jacobian", True)
    (name,) = resolve_from(fast, ast.parse("from . import no_such_module").body[0])
    assert name == (f"{PACKAGE}.kinematics", "no_such_module", False)
    init = modules()[PACKAGE]
    (top,) = resolve_from(init, ast.parse("from .core.spatial import Pose").body[0])
    assert top == (f"{PACKAGE}.core.spatial", "Pose", False)
    if moved_names():  # old flat names are mapped to the modules that hold them now
        old, new = next(iter(moved_names().items()))
        (mapped,) = resolve_from(init, ast.parse(f"from . import {old.rpartition('.')[2]}").body[0])
        assert mapped[0] == new

    assert "Robot" in lazy_robot_names(), "jacserve/__init__.py's _LAZY not read"

    graph = module_graph()
    assert sum(len(edges) for edges in graph.values()) > 40, "suspiciously few module-level imports"
    toy = {"a": ["b"], "b": ["c"], "c": ["a", "d"], "d": []}
    assert strongly_connected(toy) == [["a", "b", "c"]]
    assert shortest_cycle(toy, "b") == ["b", "c", "a", "b"] and shortest_cycle(toy, "d") == []
    layers = set(layer_graph()) | {b for edges in layer_graph().values() for b in edges}
    assert {"core", "model", "native", "kinematics", "cli", "service"} <= layers, sorted(layers)


# --------------------------------------------------------------------------------------------------
# Layer rules
# --------------------------------------------------------------------------------------------------


def test_every_module_is_in_a_layer():
    """Each module belongs to one of the known layers (a new top-level module needs a rule)."""
    homeless = [m.rel for m in modules().values() if layer_of(m.name) is None]
    assert not homeless, report("modules in no known layer (add them to ALLOWED)", homeless)


def test_jacserve_imports_name_existing_modules():
    """Every import of a jacserve module names one that exists, by its layered name (not an old flat one)."""
    bad = []
    for imp in internal(all_imports()):
        if imp.target not in modules() and imp.target not in extension_modules():
            bad.append(f"{imp.describe()}  -> no module {imp.target}")
    # Old flat names work through _compat for users, but new code imports the layered names.
    moved = moved_names()
    for module in modules().values():
        for node in ast.walk(module.tree):
            if isinstance(node, ast.ImportFrom):
                pairs = _raw_from(module, node)
            elif isinstance(node, ast.Import):
                pairs = [alias.name for alias in node.names]
            else:
                continue
            for raw in pairs:
                if raw in moved or any(raw.startswith(old + ".") for old in moved):
                    bad.append(
                        f"{module.rel}:{node.lineno}: {ast.unparse(node)}  -> old name of {canonical(raw)}"
                    )
    assert not bad, report("imports of jacserve modules that do not exist or use an old flat name", bad)


def _raw_from(module: Module, node: ast.ImportFrom) -> list[str]:
    """The absolute names ``from X import a`` may load, before the _compat mapping: ``X``, ``X.a``."""
    if node.level:
        parts = module.package.split(".")
        base = ".".join(parts[: len(parts) - (node.level - 1)] + ([node.module] if node.module else []))
    else:
        base = node.module or ""
    return [base] + [f"{base}.{alias.name}" for alias in node.names if alias.name != "*"]


def test_layers_import_only_allowed_layers():
    """Each layer imports only the layers below it (every import: module level, functions, TYPE_CHECKING)."""
    bad = []
    for imp in internal(all_imports()):
        source, target = layer_of(imp.importer.name), layer_of(imp.target)
        if source is None or target is None:
            continue  # reported by the two tests above
        if target in ALLOWED[source] or imp.target in ALLOWED_MODULES.get(source, ()):
            continue
        context = (
            " (under TYPE_CHECKING)" if imp.type_checking else "" if imp.module_level else " (in a function)"
        )
        bad.append(f"{imp.describe()}  -> {source} imports {target}{context}")
    assert not bad, report("imports that break the layering", bad)


def test_core_model_native_never_import_pinocchio():
    """core, model and native never import Pinocchio (the native reimplementation must not check itself)."""
    bad = [
        imp.describe()
        for imp in all_imports()
        if layer_of(imp.importer.name) in NO_PINOCCHIO and imp.target.split(".")[0] == "pinocchio"
    ]
    assert not bad, report("Pinocchio imported in core/model/native", bad)


def test_analysis_never_imports_pinocchio():
    """No module under analysis/ imports Pinocchio, at module level or in a function.

    Every Pinocchio call of an analysis is a named function of kinematics/.
    """
    bad = [
        imp.describe() + ("" if imp.module_level else " (in a function)")
        for imp in all_imports()
        if layer_of(imp.importer.name) == "analysis" and imp.target.split(".")[0] == "pinocchio"
    ]
    assert not bad, report("Pinocchio imported in analysis/ (put the call in a kinematics/ function)", bad)


def test_only_verify_and_the_layers_above_import_native():
    """native/ is imported by verify/ and the layers above it only, never by kinematics/ or analysis/.

    The layer table says the same: exactly the layers of :data:`NATIVE_IMPORTERS` may import native.
    """
    bad = [
        f"{imp.describe()}  -> {layer_of(imp.importer.name)} imports {imp.target}"
        for imp in internal(all_imports())
        if layer_of(imp.target) == "native" and layer_of(imp.importer.name) not in NATIVE_IMPORTERS
    ]
    assert not bad, report("imports of native/ from below verify/", bad)
    table = {layer for layer, allowed in ALLOWED.items() if "native" in allowed}
    assert table == set(NATIVE_IMPORTERS), f"ALLOWED lets {sorted(table)} import native/"


def test_package_init_does_not_import_pinocchio_at_module_level():
    """``jacserve/__init__.py`` imports Pinocchio only on first use of a name that needs it."""
    bad = [
        imp.describe()
        for imp in imports_of(PACKAGE)
        if imp.module_level and imp.target.split(".")[0] == "pinocchio"
    ]
    assert not bad, report("module-level Pinocchio imports in jacserve/__init__.py", bad)


def test_library_never_imports_front_ends():
    """No library module (core … present, robot.py, usecases/) imports cli or service."""
    bad = [
        f"{imp.describe()}  -> {layer_of(imp.target)}"
        for imp in internal(all_imports())
        if layer_of(imp.importer.name) in LIBRARY and layer_of(imp.target) in FRONT_ENDS
    ]
    assert not bad, report("library modules importing a front end", bad)


def test_front_ends_do_not_import_each_other():
    """cli, service, view and testing are independent, except that cli may import two ``server`` modules."""
    bad = []
    for imp in internal(all_imports()):
        source, target = layer_of(imp.importer.name), layer_of(imp.target)
        if (
            source != target
            and {source, target} <= set(FRONT_ENDS)
            and imp.target not in ALLOWED_MODULES.get(source, ())
        ):
            bad.append(f"{imp.describe()}  -> {source} imports {imp.target}")
    assert not bad, report("front ends importing each other", bad)


def test_nothing_below_the_facade_imports_robot():
    """Nothing but robot.py, usecases/, the entry points and the front ends imports jacserve.robot.

    TYPE_CHECKING imports count too: the facade is at the top and nothing imports it back.
    """
    facade = f"{PACKAGE}.robot"
    bad = [
        imp.describe() + (" (under TYPE_CHECKING)" if imp.type_checking else "")
        for imp in internal(all_imports())
        if (
            imp.target == facade
            or imp.target.startswith(facade + ".")
            or (imp.target == PACKAGE and imp.name in lazy_robot_names())  # `from jacserve import Robot`
        )
        and layer_of(imp.importer.name) not in MAY_IMPORT_ROBOT
    ]
    assert not bad, report("imports of jacserve.robot from below the facade", bad)


# --------------------------------------------------------------------------------------------------
# Import cycles
# --------------------------------------------------------------------------------------------------


def test_module_import_graph_has_no_cycles():
    """The modules' module-level imports (not in functions, not under TYPE_CHECKING) form no cycle."""
    graph = module_graph()
    bad = []
    for component in strongly_connected(graph):
        for cycle in cycles_through(graph, component):
            steps = [graph[a][b].describe() for a, b in itertools.pairwise(cycle)]
            bad.append(" -> ".join(cycle) + "\n    " + "\n    ".join(steps))
    assert not bad, report("module-level import cycles", bad)


def test_kinematics_modules_form_no_import_cycle_at_run_time():
    """kinematics/'s modules import each other without a cycle, imports in functions included.

    (``TYPE_CHECKING`` imports never run and do not count.) A lazy import inside a function hides a
    cycle from the module-level check but not from the design: the shared piece belongs below both.
    """
    inside = {name for name in modules() if layer_of(name) == "kinematics"}
    graph: dict[str, dict[str, Import]] = {name: {} for name in inside}
    for imp in internal(all_imports()):
        source, target = imp.importer.name, imp.target
        if not imp.type_checking and source in inside and target in inside and source != target:
            graph[source].setdefault(target, imp)
    bad = []
    for component in strongly_connected(graph):
        for cycle in cycles_through(graph, component):
            steps = [graph[a][b].describe() for a, b in itertools.pairwise(cycle)]
            bad.append(" -> ".join(cycle) + "\n    " + "\n    ".join(steps))
    assert not bad, report("run-time import cycles in kinematics/", bad)


def test_layer_graph_has_no_cycles():
    """The layers, over all imports (lazy ones in functions and TYPE_CHECKING ones too), form no cycle.

    Each layer is one node; for each group of layers
    caught in cycles, the shortest cycle through each of its layers is listed with its imports.
    """
    graph = layer_graph()
    bad = []
    for component in strongly_connected(graph):
        for cycle in cycles_through(graph, component):
            steps = []
            for a, b in itertools.pairwise(cycle):
                edge = list(dict.fromkeys(i.describe() for i in graph[a][b]))
                steps.append(f"{a} -> {b}: " + "\n        ".join(edge))
            bad.append(" -> ".join(cycle) + "\n    " + "\n    ".join(steps))
    assert not bad, report("layer cycles", bad)


#: Runtime import cycles allowed for now, each as the set of its modules. kinematics.fast <->
#: kinematics.jacobian is being removed on another branch (issue 23, item 9): drop it from here
#: once that is merged.
ALLOWED_RUNTIME_CYCLES: tuple[frozenset, ...] = ()


def runtime_graph() -> dict[str, dict[str, Import]]:
    """Module -> {imported jacserve module: first such import}, for every import that can run.

    Module-level imports, imports in functions (lazy ones run on first call) and literal
    ``importlib.import_module`` calls count; those under ``if TYPE_CHECKING:`` never run and do
    not. An import of ``jacserve.a.b`` is an edge to ``jacserve.a.b`` itself (its package's
    ``__init__`` is not counted). Self-edges are left out.
    """
    graph: dict[str, dict[str, Import]] = {name: {} for name in modules()}
    for imp in internal(all_imports()):
        if not imp.type_checking and imp.target in modules() and imp.target != imp.importer.name:
            graph[imp.importer.name].setdefault(imp.target, imp)
    return graph


def test_runtime_import_graph_has_no_cycles():
    """No module imports, at module level or in a function, a module that imports it back.

    A function-level import only defers a cycle: the two modules still depend on each other,
    and the one below the other in the design should not need the one above. Every cycle is
    listed with its imports, except those in :data:`ALLOWED_RUNTIME_CYCLES`.
    """
    graph = runtime_graph()
    bad = []
    for component in strongly_connected(graph):
        for cycle in cycles_through(graph, component):
            if frozenset(cycle) in ALLOWED_RUNTIME_CYCLES:
                continue
            steps = [graph[a][b].describe() for a, b in itertools.pairwise(cycle)]
            bad.append(" -> ".join(cycle) + "\n    " + "\n    ".join(steps))
    assert not bad, report("runtime import cycles (function-level imports included)", bad)


def test_the_runtime_cycle_check_sees_function_level_imports():
    """The runtime graph has the edges a lazy import makes (and the module-level graph has not)."""
    lazy = [i for i in internal(all_imports()) if not i.module_level and not i.type_checking]
    lazy = [i for i in lazy if i.target in modules() and i.target != i.importer.name]
    assert lazy, "no function-level import of a jacserve module found: the check would be vacuous"
    runtime, module_level = runtime_graph(), module_graph()
    for imp in lazy:
        assert imp.target in runtime[imp.importer.name], imp.describe()
    assert any(imp.target not in module_level[imp.importer.name] for imp in lazy)


# --------------------------------------------------------------------------------------------------
# Private attributes and names
# --------------------------------------------------------------------------------------------------

#: Private-looking but documented attributes, allowed on any object: namedtuple's public API.
ALLOWED_PRIVATE_ATTRIBUTES = frozenset({"_replace", "_asdict", "_fields", "_make", "_field_defaults"})
#: Documented private-named functions of the standard library.
ALLOWED_PRIVATE_DOTTED = frozenset(
    {"sys._getframe", "os._exit", "sys._current_frames", "sys._is_gil_enabled"}
) | {
    # xacro's $(find) hook, which xacrodoc (a roboticstoolbox dependency) replaces process-wide on
    # import: model/xacro.py sets it for each expansion and puts it back (see its _resolving).
    "substitution_args._eval_find",
}
#: Files exempt from the rule: hand-unrolled numba kernels.
PRIVATE_ACCESS_EXEMPT = frozenset({"src/jacserve/kinematics/_fastkernels.py"})


def _is_own(value: ast.expr) -> bool:
    """``self``, ``cls`` or ``super()``: an object's access to its own private state."""
    if isinstance(value, ast.Name):
        return value.id in {"self", "cls"}
    return isinstance(value, ast.Call) and isinstance(value.func, ast.Name) and value.func.id == "super"


def test_no_access_to_other_objects_private_attributes():
    """No ``x._name`` (nor ``getattr(x, "_name")``) where x is not self, cls or super()."""
    bad = []
    for module in modules().values():
        if module.rel in PRIVATE_ACCESS_EXEMPT:
            continue
        for node in ast.walk(module.tree):
            if isinstance(node, ast.Attribute) and is_private(node.attr):
                value, attr = node.value, node.attr
            elif (
                isinstance(node, ast.Call)
                and isinstance(node.func, ast.Name)
                and node.func.id in {"getattr", "setattr", "hasattr", "delattr"}
                and len(node.args) >= 2
                and isinstance(node.args[1], ast.Constant)
                and isinstance(node.args[1].value, str)
                and is_private(node.args[1].value)
            ):
                value, attr = node.args[0], node.args[1].value
            else:
                continue
            if _is_own(value) or attr in ALLOWED_PRIVATE_ATTRIBUTES:
                continue
            if isinstance(node, ast.Attribute) and dotted(node) in ALLOWED_PRIVATE_DOTTED:
                continue
            if isinstance(node, ast.Call) and f"{ast.unparse(value)}.{attr}" in ALLOWED_PRIVATE_DOTTED:
                continue  # getattr(x, "_name") of an allowed x._name
            bad.append((module.rel, node.lineno, ast.unparse(node)))
    assert not bad, report(
        "accesses to another object's private attributes",
        (f"{path}:{line}: {text}" for path, line, text in sorted(bad)),
    )


def test_no_imports_of_private_names_across_modules():
    """No ``from jacserve.x import _private`` (nor a private module) from outside the module's own package.

    A private submodule may be imported by its siblings (``from . import _fastkernels`` in
    kinematics/fast.py); jacserve/__init__.py may import from jacserve._compat.
    """
    bad = []
    for imp in internal(all_imports()):
        importer = imp.importer
        if imp.name is not None and is_private(imp.name) and not imp.submodule:
            if imp.target == importer.name:
                continue  # its own name
            if importer.name == PACKAGE and imp.target == f"{PACKAGE}._compat":
                continue
            bad.append(f"{imp.describe()}  -> private name {imp.name} of {imp.target}")
            continue
        # A private module (some segment `_x`) is imported only from within the package holding it.
        parts = imp.target.split(".")
        for i, part in enumerate(parts):
            if is_private(part) and importer.package != ".".join(parts[:i]) and importer.name != imp.target:
                if importer.name == PACKAGE and imp.target == f"{PACKAGE}._compat":
                    break
                bad.append(f"{imp.describe()}  -> private module {imp.target}")
                break
    assert not bad, report("imports of another module's private names", bad)


# --------------------------------------------------------------------------------------------------
# Function length
# --------------------------------------------------------------------------------------------------

MAX_FUNCTION_LINES = 80
LENGTH_EXEMPT = frozenset({"src/jacserve/kinematics/_fastkernels.py"})  # hand-unrolled kernels


def test_no_function_longer_than_80_lines():
    """No function or method spans more than 80 lines (``def`` to last line, decorators excluded)."""
    bad = []
    for module in modules().values():
        if module.rel in LENGTH_EXEMPT:
            continue
        for qualname, node in functions(module.tree):
            length = node.end_lineno - node.lineno + 1
            if length > MAX_FUNCTION_LINES:
                bad.append((length, f"{module.rel}:{node.lineno}: {qualname} is {length} lines"))
    bad.sort(key=lambda item: -item[0])
    assert not bad, report(f"functions longer than {MAX_FUNCTION_LINES} lines", (line for _, line in bad))


MAX_CLASS_LINES = 300


def test_no_class_longer_than_300_lines():
    """No class spans more than 300 lines: logic lives where it belongs, not in one god object."""
    bad = []
    for module in modules().values():
        for node in ast.walk(module.tree):
            if isinstance(node, ast.ClassDef):
                length = node.end_lineno - node.lineno + 1
                if length > MAX_CLASS_LINES:
                    bad.append(f"{module.rel}:{node.lineno}: class {node.name} is {length} lines")
    assert not bad, report(f"classes longer than {MAX_CLASS_LINES} lines", bad)


# --------------------------------------------------------------------------------------------------
# No linear algebra in the front ends
# --------------------------------------------------------------------------------------------------

LINALG_MODULES = ("numpy.linalg", "scipy.linalg")
LINALG_FUNCTIONS = frozenset(
    f"numpy.{name}"
    for name in ("cross", "dot", "einsum", "outer", "inner", "matmul", "vdot", "tensordot", "kron", "trace")
)


def _is_linalg(name: str | None) -> bool:
    """A name of numpy.linalg / scipy.linalg or one of the forbidden numpy products."""
    if name is None:
        return False
    return name in LINALG_FUNCTIONS or any(name == m or name.startswith(m + ".") for m in LINALG_MODULES)


def _aliases(tree: ast.Module) -> dict[str, str]:
    """Local name -> what it stands for (``np`` -> ``numpy``, ``norm`` -> ``numpy.linalg.norm``)."""
    names = {"np": "numpy", "numpy": "numpy", "scipy": "scipy"}
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.asname:
                    names[alias.asname] = alias.name
                else:
                    top = alias.name.partition(".")[0]
                    names[top] = top
        elif isinstance(node, ast.ImportFrom) and not node.level and node.module:
            for alias in node.names:
                names[alias.asname or alias.name] = f"{node.module}.{alias.name}"
    return names


class _LinalgFinder(ast.NodeVisitor):
    """Finds linear algebra: numpy/scipy linalg names, the forbidden products, ``@`` and ``@=``."""

    def __init__(self, aliases: dict[str, str]) -> None:
        self.aliases = aliases
        self.found: list[tuple[int, str]] = []

    def _resolve(self, node: ast.expr) -> str | None:
        name = dotted(node)
        if name is None:
            return None
        head, _, rest = name.partition(".")
        if head not in self.aliases:
            return None
        return self.aliases[head] + (f".{rest}" if rest else "")

    def visit_Attribute(self, node: ast.Attribute) -> None:
        if _is_linalg(self._resolve(node)):
            self.found.append((node.lineno, ast.unparse(node)))
        else:
            self.generic_visit(node)

    def visit_Name(self, node: ast.Name) -> None:
        if isinstance(node.ctx, ast.Load) and _is_linalg(self._resolve(node)):
            self.found.append((node.lineno, node.id))

    def visit_BinOp(self, node: ast.BinOp) -> None:
        if isinstance(node.op, ast.MatMult):
            self.found.append((node.lineno, f"@ in {ast.unparse(node)}"))
        self.generic_visit(node)

    def visit_AugAssign(self, node: ast.AugAssign) -> None:
        if isinstance(node.op, ast.MatMult):
            self.found.append((node.lineno, ast.unparse(node)))
        self.generic_visit(node)

    def visit_Import(self, node: ast.Import) -> None:
        for alias in node.names:
            if _is_linalg(alias.name):
                self.found.append((node.lineno, ast.unparse(node)))

    def visit_ImportFrom(self, node: ast.ImportFrom) -> None:
        module = node.module or ""
        if not node.level and (
            _is_linalg(module) or any(_is_linalg(f"{module}.{a.name}") for a in node.names)
        ):
            self.found.append((node.lineno, ast.unparse(node)))


def test_front_ends_contain_no_linear_algebra():
    """cli/ and service/ call the library for every computation: no linalg, products or ``@`` there."""
    bad = []
    for module in modules().values():
        if layer_of(module.name) not in FRONT_ENDS:
            continue
        finder = _LinalgFinder(_aliases(module.tree))
        finder.visit(module.tree)
        bad += [f"{module.rel}:{line}: {text}" for line, text in sorted(finder.found)]
    assert not bad, report("linear algebra in the front ends", bad)


# --------------------------------------------------------------------------------------------------
# What an import really loads (subprocesses)
# --------------------------------------------------------------------------------------------------

_PROBE = r"""
import importlib, json, os, sys, traceback

target, watched = sys.argv[1], set(sys.argv[2].split(","))
first = {}

class Spy:
    def find_spec(self, name, path=None, target=None):
        top = name.partition(".")[0]
        if top in watched and top not in first:
            here = os.sep + "jacserve" + os.sep
            first[top] = [f"{f.filename}:{f.lineno} ({f.name})" for f in traceback.extract_stack()
                          if here in f.filename]
        return None

sys.meta_path.insert(0, Spy())
importlib.import_module(target)
loaded = sorted(m for m in sys.modules if m.partition(".")[0] in watched)
print(json.dumps({"loaded": loaded, "first": first}))
"""


def _loaded_by(module: str, watched: Iterable[str]) -> dict:
    """Import ``module`` in a fresh interpreter: which watched packages it loaded, and from where."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(SRC), *filter(None, [env.get("PYTHONPATH")])])
    done = subprocess.run(
        [sys.executable, "-c", _PROBE, module, ",".join(watched)],
        capture_output=True,
        text=True,
        cwd=REPO,
        env=env,
        timeout=120,
        check=False,
    )
    assert done.returncode == 0, f"import {module} failed:\n{done.stderr}"
    return json.loads(done.stdout.strip().splitlines()[-1])


def _loaded_message(module: str, result: dict) -> str:
    lines = [f"import {module} loaded {', '.join(sorted(result['first']))}"]
    for top, stack in sorted(result["first"].items()):
        lines.append(f"{top} first imported via:")
        lines += [f"    {frame.replace(f'{REPO}{os.sep}', '')}" for frame in stack]
        lines += [] if stack else ["    (no jacserve frame on the stack)"]
    return "\n  ".join(lines)


def test_importing_native_does_not_load_pinocchio():
    """``import jacserve.native`` never loads Pinocchio (the cross-check must not check itself)."""
    result = _loaded_by(f"{PACKAGE}.native", ["pinocchio"])
    assert not result["loaded"], _loaded_message(f"{PACKAGE}.native", result)


def test_importing_the_package_is_light():
    """``import jacserve`` loads neither Pinocchio nor numba (``jacserve --help`` starts fast)."""
    result = _loaded_by(PACKAGE, ["pinocchio", "numba"])
    assert not result["loaded"], _loaded_message(PACKAGE, result)


# --------------------------------------------------------------------------------------------------
# Cited documents
# --------------------------------------------------------------------------------------------------

CITED_DOCUMENT = re.compile(r"\b[\w/.-]+\.md\b")
URL = re.compile(r"[a-z][a-z0-9+.-]*://\S+", re.IGNORECASE)
DOCUMENT_ROOTS = (REPO, REPO / "docs", REPO / "models")


def test_every_cited_document_exists():
    """Every ``NAME.md`` cited in src/**/*.py or README.md exists (at the root, under docs/ or models/)."""
    sources = sorted(p for p in SRC.rglob("*.py") if "__pycache__" not in p.parts) + [REPO / "README.md"]
    citations: dict[str, list[str]] = defaultdict(list)
    for path in sources:
        if not path.exists():
            continue
        for lineno, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            for match in CITED_DOCUMENT.finditer(URL.sub(" ", line)):
                citations[match.group()].append(f"{path.relative_to(REPO).as_posix()}:{lineno}")
    assert citations, "no document cited anywhere: the scan is broken"
    missing = {
        doc: where
        for doc, where in citations.items()
        if not any((root / doc.lstrip("/")).is_file() for root in DOCUMENT_ROOTS)
    }
    assert not missing, report(
        "cited documents that do not exist (looked in ./, docs/, models/)",
        (f"{doc}: cited at {', '.join(where)}" for doc, where in sorted(missing.items())),
    )
