"""The package's import structure, read with ``ast`` from the sources (module-level and
function-local imports alike):

(a) no import cycle between modules (a function-local import hides a cycle from Python, not from
    this test);
(b) no private name (``_x``; ``_core`` and dunders aside) imported from, or read off, another module;
(c) only ``supsafe.ros2`` itself and the command line (``supsafe.cli``) import ``supsafe.ros2``: the
    rest of the package runs without ROS.

``KNOWN_OFFENDERS`` lists the findings still being worked on (module, reason); the test tolerates
exactly those, fails on any new one, and fails on an entry that no longer happens (remove it).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE_DIR = Path(__file__).resolve().parents[2] / "python" / "supsafe"

#: Private modules that are part of the design: the C++ extension, and the old-path aliases that
#: only the package's __init__ installs.
ALLOWED_PRIVATE = {("*", "_core"), ("supsafe", "_compat")}
#: Where supsafe.ros2 may be imported.
ROS_USERS = ("supsafe.ros2", "supsafe.cli")

#: Findings tolerated while their areas are being reworked (each a (module, reason) pair as
#: :func:`findings` words it). Empty it as they go; a new finding is never added here.
KNOWN_OFFENDERS: set = set()


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE_DIR.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _sources() -> dict:
    return {_module_name(p): p for p in sorted(PACKAGE_DIR.rglob("*.py"))}


def _is_private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def _allowed_private(module: str, name: str) -> bool:
    return ("*", name) in ALLOWED_PRIVATE or (module, name) in ALLOWED_PRIVATE


class _ModuleImports(ast.NodeVisitor):
    """The supsafe modules one module imports, and its uses of other modules' private names."""

    def __init__(self, module: str, is_package: bool, modules: set) -> None:
        self.module = module
        self.package = module if is_package else module.rpartition(".")[0]
        self.modules = modules | {"supsafe._core"}
        self.imports: set = set()
        self.private: set = set()
        self.bound: dict = {}  # local name -> the supsafe module it is bound to

    def _resolve(self, node: ast.ImportFrom) -> str:
        if not node.level:
            return node.module or ""
        base = self.package.split(".")
        base = base[: len(base) - (node.level - 1)] if node.level > 1 else base
        return ".".join(base + ([node.module] if node.module else []))

    def visit_Import(self, node: ast.Import) -> None:
        for alias in node.names:
            if alias.name == "supsafe" or alias.name.startswith("supsafe."):
                self.imports.add(alias.name)
                if alias.asname:
                    self.bound[alias.asname] = alias.name
                else:
                    self.bound["supsafe"] = "supsafe"
                for part in alias.name.split(".")[1:]:
                    if _is_private(part) and not _allowed_private(self.module, part):
                        self.private.add(f"imports private module {alias.name}")

    def visit_ImportFrom(self, node: ast.ImportFrom) -> None:
        target = self._resolve(node)
        if not (target == "supsafe" or target.startswith("supsafe.")):
            return
        for alias in node.names:
            sub = f"{target}.{alias.name}"
            if sub in self.modules:  # `from pkg import module`
                self.imports.add(sub)
                self.bound[alias.asname or alias.name] = sub
            else:
                self.imports.add(target)
            if _is_private(alias.name) and not _allowed_private(self.module, alias.name):
                self.private.add(f"imports private {alias.name} from {target}")

    def visit_Attribute(self, node: ast.Attribute) -> None:
        owner = self._module_of(node.value)
        if owner is not None and owner != self.module and _is_private(node.attr) \
                and f"{owner}.{node.attr}" not in self.modules and not _allowed_private(self.module, node.attr):
            self.private.add(f"uses private {owner}.{node.attr}")
        self.generic_visit(node)

    def _module_of(self, node: ast.AST):
        if isinstance(node, ast.Name):
            return self.bound.get(node.id)
        if isinstance(node, ast.Attribute):
            owner = self._module_of(node.value)
            if owner is not None and f"{owner}.{node.attr}" in self.modules:
                return f"{owner}.{node.attr}"
        return None


def _scan() -> dict:
    sources = _sources()
    modules = set(sources)
    out = {}
    for name, path in sources.items():
        visitor = _ModuleImports(name, path.name == "__init__.py", modules)
        visitor.visit(ast.parse(path.read_text(), filename=str(path)))
        # An import of `pkg.mod` runs pkg's __init__ too, but that is no edge of this module's own:
        # only the modules named count (else every package would be in a cycle with its children).
        visitor.imports = {m for m in visitor.imports if m in modules and m != name}
        out[name] = visitor
    return out


def _cycles(graph: dict) -> list:
    """The strongly connected components of more than one module (Tarjan), each with one cycle."""
    index: dict = {}
    low: dict = {}
    stack: list = []
    on_stack: set = set()
    components = []

    def connect(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                connect(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = set()
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.add(w)
                if w == v:
                    break
            if len(component) > 1:
                components.append(component)

    for v in sorted(graph):
        if v not in index:
            connect(v)
    return [(sorted(c), _one_cycle(graph, c)) for c in components]


def _one_cycle(graph: dict, component: set) -> list:
    start = min(component)
    paths = {start: [start]}
    frontier = [start]
    while frontier:  # breadth first inside the component, back to the start
        nxt = []
        for v in frontier:
            for w in sorted(graph[v] & component):
                if w == start:
                    return paths[v] + [start]
                if w not in paths:
                    paths[w] = paths[v] + [w]
                    nxt.append(w)
        frontier = nxt
    return [start]


def findings() -> set:
    scan = _scan()
    found = set()
    for members, cycle in _cycles({m: v.imports for m, v in scan.items()}):
        found.add((members[0], "import cycle: " + " -> ".join(cycle)))
    for name, visitor in scan.items():
        found.update((name, reason) for reason in visitor.private)
        if not name.startswith(ROS_USERS):
            found.update((name, f"imports {m} (ROS)") for m in visitor.imports
                         if m == "supsafe.ros2" or m.startswith("supsafe.ros2."))
    return found


def test_no_new_import_cycle_private_name_or_ros_import():
    new = sorted(findings() - KNOWN_OFFENDERS)
    assert not new, "architecture findings:\n" + "\n".join(f"  {m}: {r}" for m, r in new)


def test_known_offenders_are_still_offenders():
    fixed = sorted(KNOWN_OFFENDERS - findings())
    assert not fixed, "fixed, remove from KNOWN_OFFENDERS:\n" + "\n".join(f"  {m}: {r}" for m, r in fixed)


@pytest.mark.parametrize("source, expected", [
    ("from .a import _hidden\n", "imports private _hidden from supsafe.pkg.a"),
    ("from . import a\nx = a._hidden\n", "uses private supsafe.pkg.a._hidden"),
    ("import supsafe.pkg.a as m\nm._hidden()\n", "uses private supsafe.pkg.a._hidden"),
    ("def f():\n    from ..pkg.a import _hidden\n", "imports private _hidden from supsafe.pkg.a"),
])
def test_a_private_name_from_another_module_is_found(source, expected):
    visitor = _ModuleImports("supsafe.pkg.b", False, {"supsafe.pkg", "supsafe.pkg.a", "supsafe.pkg.b"})
    visitor.visit(ast.parse(source))
    assert visitor.private == {expected}


def test_a_cycle_through_a_function_local_import_is_found():
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert _cycles(graph) == [(["a", "b", "c"], ["a", "b", "c", "a"])]
