"""python/supsafe/_core.pyi matches the built extension: the same public classes, functions, enums and
constants, and per class the same public members (methods, properties, enum values). The stub is
parsed with ``ast``; regenerate it with pybind11-stubgen (``pybind11-stubgen supsafe._core -o python``
against the build) when the bindings change."""

from __future__ import annotations

import ast
import enum
import inspect
from pathlib import Path

import pytest

from supsafe import _core

STUB = Path(__file__).resolve().parents[2] / "python" / "supsafe" / "_core.pyi"


def public(names) -> set[str]:
    return {n for n in names if not n.startswith("_")}


def stub_members(body: list[ast.stmt]) -> dict[str, ast.stmt]:
    """Names a class or module body defines: classes, functions (a property's setter counts once)
    and annotated or plain assignments."""
    out: dict[str, ast.stmt] = {}
    for node in body:
        if isinstance(node, (ast.ClassDef, ast.FunctionDef)):
            out.setdefault(node.name, node)
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            out.setdefault(node.target.id, node)
        elif isinstance(node, ast.Assign):
            for target in node.targets:
                if isinstance(target, ast.Name):
                    out.setdefault(target.id, node)
    return out


STUB_TREE = ast.parse(STUB.read_text(encoding="utf-8"))
STUB_TOP = stub_members(STUB_TREE.body)
MODULE_TOP = {n: getattr(_core, n) for n in public(dir(_core))}
CLASSES = sorted(n for n, v in MODULE_TOP.items() if inspect.isclass(v))


def module_members(cls: type) -> set[str]:
    """Public names the class itself defines (not those inherited from pybind11's or enum's bases)."""
    names = public(vars(cls))
    if issubclass(cls, enum.Enum):
        names |= public(cls.__members__)
    return names


def test_the_stub_names_every_public_name_of_the_module_and_no_other():
    stub = public(STUB_TOP)
    assert sorted(set(MODULE_TOP) - stub) == [], "in the module, missing from _core.pyi"
    assert sorted(stub - set(MODULE_TOP)) == [], "in _core.pyi, not in the module"


def test_the_stub_says_what_kind_each_name_is():
    for name, value in MODULE_TOP.items():
        node = STUB_TOP[name]
        if inspect.isclass(value):
            assert isinstance(node, ast.ClassDef), name
        elif callable(value):
            assert isinstance(node, ast.FunctionDef), name
        else:
            assert isinstance(node, (ast.AnnAssign, ast.Assign)), name


def test_the_stub_all_lists_the_public_names():
    declared = next(
        n for n in STUB_TREE.body if isinstance(n, ast.AnnAssign) and getattr(n.target, "id", "") == "__all__"
    )
    assert sorted(ast.literal_eval(declared.value)) == sorted(MODULE_TOP)


@pytest.mark.parametrize("name", CLASSES)
def test_each_class_has_the_same_public_members_in_the_stub(name):
    cls = MODULE_TOP[name]
    node = STUB_TOP[name]
    assert isinstance(node, ast.ClassDef)
    stub = public(stub_members(node.body))
    module = module_members(cls)
    assert sorted(module - stub) == [], f"{name}: in the module, missing from _core.pyi"
    assert sorted(stub - module) == [], f"{name}: in _core.pyi, not in the module"


def test_the_stub_states_the_module_version():
    node = STUB_TOP["__version__"]
    assert isinstance(node, ast.AnnAssign) and ast.literal_eval(node.value) == _core.__version__


def test_a_parameter_that_defaults_to_none_is_typed_to_take_none():
    """mypy cannot check this in the stub (its "assignment" code is off there for the generator's
    ``__hash__: ClassVar[None] = None``); pybind11 names a pointer argument without ``| None``, so a
    regenerated stub needs ``Simulator(centerline: Centerline | None = None)`` edited back."""
    implicit = []
    for fn in (n for n in ast.walk(STUB_TREE) if isinstance(n, ast.FunctionDef)):
        args = fn.args.posonlyargs + fn.args.args
        pairs = list(zip(args[len(args) - len(fn.args.defaults):], fn.args.defaults))
        pairs += [(a, d) for a, d in zip(fn.args.kwonlyargs, fn.args.kw_defaults) if d is not None]
        for arg, default in pairs:
            if not (isinstance(default, ast.Constant) and default.value is None) or arg.annotation is None:
                continue
            annotation = ast.unparse(arg.annotation)
            if "None" not in annotation and annotation not in ("typing.Any", "object"):
                implicit.append(f"{fn.name}({arg.arg}: {annotation} = None)")
    assert implicit == []
