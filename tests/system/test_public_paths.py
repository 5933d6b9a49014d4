"""Each public name of labkit has one public path, as httpx's ``tests/test_exported_members.py``
checks its ``__all__``.

A module is public when no part of its dotted path after ``labkit`` starts with ``_``. Its
``__all__`` is what it exports; a name is exported by one public module only, and a public
module exports only what it defines or what its own package's private modules define (a
facade such as ``labkit.sim`` over ``labkit.sim._loop``), never another package's names.
"""

from __future__ import annotations

import ast
import importlib
import pkgutil
import sys
import types
from pathlib import Path

import pytest

import labkit

ROOT = Path(__file__).resolve().parents[2]


def _public(name: str) -> bool:
    return not any(part.startswith("_") for part in name.split(".")[1:])


def _public_modules() -> list[str]:
    names = ["labkit"] + [m.name for m in pkgutil.walk_packages(labkit.__path__, "labkit.")]
    return sorted(n for n in names if _public(n))


MODULES = _public_modules()


def _binding(tree: ast.Module, name: str) -> ast.AST | None:
    """The module-level statement of ``tree`` that binds ``name`` (the last one)."""
    found = None
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)) and \
                node.name == name:
            found = node
        elif isinstance(node, (ast.Assign, ast.AnnAssign)):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            if any(isinstance(e, ast.Name) and e.id == name for t in targets for e in ast.walk(t)):
                found = node
        elif isinstance(node, (ast.Import, ast.ImportFrom)):
            if any((a.asname or a.name.split(".")[0]) == name for a in node.names):
                found = node
    return found


def problems_of(module: types.ModuleType) -> list[str]:
    """What breaks the one-path rule in one public module (empty when it holds)."""
    name, path = module.__name__, Path(module.__file__)
    exported = getattr(module, "__all__", None)
    if exported is None:
        return [f"{name} has no __all__"]
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    tree = ast.parse(path.read_text(encoding="utf-8"))
    out = []
    for item in exported:
        if item.startswith("__") and item.endswith("__"):
            continue                                   # __version__ and the like
        if not hasattr(module, item):
            out.append(f"{name}.__all__ lists {item!r}, which it does not have")
            continue
        node = _binding(tree, item)
        if node is None:
            out.append(f"{name}.__all__ lists {item!r}, which it does not bind")
        elif isinstance(node, ast.Import):
            out.append(f"{name} re-exports the module {item!r}")
        elif isinstance(node, ast.ImportFrom):
            source = _absolute(node, package)
            own_private = source.startswith(package + ".") and \
                source[len(package) + 1:].split(".")[0].startswith("_")
            if not own_private:
                out.append(f"{name} re-exports {item!r} from {source}: export it there only")
    return out


def _absolute(node: ast.ImportFrom, package: str) -> str:
    if not node.level:
        return node.module or ""
    base = package.split(".")[:len(package.split(".")) - node.level + 1]
    return ".".join(base + ([node.module] if node.module else []))


def owners() -> dict[int, list[str]]:
    """``id(object)`` → the public paths that export it (objects only: a number or a string
    has no identity to share)."""
    found: dict[int, list[str]] = {}
    for name in MODULES:
        module = importlib.import_module(name)
        for item in getattr(module, "__all__", ()):
            value = getattr(module, item, None)
            if value is None or isinstance(value, (int, float, str, bytes, bool)):
                continue
            found.setdefault(id(value), []).append(f"{name}.{item}")
    return found


@pytest.mark.parametrize("name", MODULES)
def test_each_public_module_exports_only_what_it_or_its_private_modules_define(name):
    assert problems_of(importlib.import_module(name)) == []


def test_no_object_has_two_public_paths():
    shared = sorted(paths for paths in owners().values() if len(paths) > 1)
    assert not shared, "exported by more than one public module:\n" + \
        "\n".join(", ".join(p) for p in shared)


def test_the_root_exports_only_the_version():
    assert labkit.__all__ == ["__version__"]


def test_every_private_modules_public_function_is_reachable_from_its_facade():
    """A function or class a facade's private module makes public (no ``_``, in its
    ``__all__``) is exported by the facade: nothing public hides behind a private path."""
    hidden = []
    for info in pkgutil.walk_packages(labkit.__path__, "labkit."):
        parts = info.name.split(".")
        if len(parts) != 3 or not parts[2].startswith("_") or parts[1].startswith("_"):
            continue
        module, facade = importlib.import_module(info.name), importlib.import_module(
            ".".join(parts[:2]))
        for item in getattr(module, "__all__", ()):
            value = getattr(module, item)
            if isinstance(value, (types.FunctionType, type)) and \
                    getattr(value, "__module__", "") == info.name and \
                    getattr(facade, item, None) is not value:
                hidden.append(f"{info.name}.{item}")
    assert not hidden, "public in a private module but not in its facade:\n" + "\n".join(hidden)


def test_the_checker_finds_a_planted_second_path(tmp_path, monkeypatch):
    """A package whose facade re-exports a sibling public module's name, a module without
    ``__all__`` and one listing a name it lacks are each named."""
    pkg = tmp_path / "planted"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("from .public import thing\n__all__ = ['thing']\n")
    (pkg / "public.py").write_text("def thing():\n    pass\n__all__ = ['thing']\n")
    (pkg / "bare.py").write_text("def other():\n    pass\n")
    (pkg / "liar.py").write_text("__all__ = ['ghost']\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    for name in list(sys.modules):
        if name.startswith("planted"):
            del sys.modules[name]
    facade = importlib.import_module("planted")
    assert problems_of(facade) == ["planted re-exports 'thing' from planted.public: export it "
                                   "there only"]
    assert problems_of(importlib.import_module("planted.bare")) == ["planted.bare has no __all__"]
    assert problems_of(importlib.import_module("planted.liar")) == [
        "planted.liar.__all__ lists 'ghost', which it does not have"]
