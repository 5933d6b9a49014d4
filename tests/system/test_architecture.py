"""The import graph of ``labkit/`` follows ARCHITECTURE.md: no cycle, no upward import, and
one way to defer an import.

Every ``import`` and ``from … import`` of a labkit module is read from the source (AST), at
module level and inside functions alike: an import inside a function hides a dependency from
the reader, not from this test.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PACKAGE = ROOT / "labkit"

#: Lowest first; a module may import its own layer and the ones below (ARCHITECTURE.md).
LAYERS = [
    {"labkit._base", "labkit.errors"},
    {"labkit.models", "labkit.controllers", "labkit.metrics", "labkit.data"},
    {"labkit.sim"},
    {"labkit.identify", "labkit.tuning", "labkit.analysis", "labkit.rig"},
    {"labkit.plots", "labkit.widgets", "labkit.sources"},
    {"labkit.course"},
    {"labkit.report", "labkit.grading", "labkit.cli", "labkit"},
]
#: The documented exception: a result's ``.plot()`` (any function) may import the plots.
PLOTS = "labkit.plots"


def _modules() -> dict[str, Path]:
    mods = {}
    for path in PACKAGE.rglob("*.py"):
        parts = path.relative_to(ROOT).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        mods[name] = path
    return mods


MODULES = _modules()
TREES = {name: ast.parse(path.read_text(encoding="utf-8")) for name, path in MODULES.items()}


def _imports(name: str, path: Path) -> list[tuple[str, bool, int]]:
    """``(imported module, at module level, line)`` of each labkit import in ``path``."""
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    tree = TREES[name]
    top = {id(node) for node in tree.body}
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[:len(package.split(".")) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            for alias in node.names:
                child = f"{target}.{alias.name}"
                found.append((child if child in MODULES else target, id(node) in top,
                              node.lineno))
        elif isinstance(node, ast.Import):
            found += [(a.name, id(node) in top, node.lineno) for a in node.names]
    return [(t, at_top, line) for t, at_top, line in found if t.split(".")[0] == "labkit"]


GRAPH = {name: _imports(name, path) for name, path in MODULES.items()}


def _layer(module: str) -> int:
    unit = ".".join(module.split(".")[:2])   # a folder or a module of labkit/: one layer each
    for i, layer in enumerate(LAYERS):
        if unit in layer:
            return i
    raise AssertionError(f"{module} is in no layer: add it to LAYERS and ARCHITECTURE.md")


def test_every_module_has_a_layer():
    for name in MODULES:
        _layer(name)


def test_no_module_imports_a_higher_layer():
    upward = []
    for name, imports in GRAPH.items():
        for target, at_top, line in imports:
            if _layer(target) > _layer(name) and not (target == PLOTS and not at_top):
                upward.append(f"{MODULES[name].relative_to(ROOT)}:{line} imports {target}")
    assert not upward, "upward imports:\n" + "\n".join(upward)


def test_the_import_graph_has_no_cycle():
    graph = {name: {t for t, _, _ in imports if t in MODULES and t != name}
             for name, imports in GRAPH.items()}
    # a package's __init__ importing its own submodules is how a package is built
    for name in graph:
        graph[name] = {t for t in graph[name] if not t.startswith(name + ".")}
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(node: str) -> None:
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                cycle = stack[stack.index(nxt):] + [nxt]
                pytest.fail("import cycle: " + " -> ".join(cycle))
            if nxt not in state:
                visit(nxt)
        stack.pop()
        state[node] = 2

    for node in sorted(graph):
        if node not in state:
            visit(node)


def test_the_checker_sees_a_lazy_import():
    """The graph reads imports inside functions too (the old lazy cycle hid in one)."""
    lazy = [(name, target) for name, imports in GRAPH.items()
            for target, at_top, _ in imports if not at_top]
    assert ("labkit.sim._loop", PLOTS) in lazy


def test_no_module_reaches_into_another_packages_private_names():
    """``from labkit.x import _name`` only inside one package: a private name is not an API."""

    def unit(module: str) -> str:
        path = MODULES[module]
        return module if path.name == "__init__.py" else module.rsplit(".", 1)[0]

    private = []
    for name, path in MODULES.items():
        for node in ast.walk(TREES[name]):
            if not isinstance(node, ast.ImportFrom) or node.module == "__future__":
                continue
            for target, _, line in GRAPH[name]:
                if line != node.lineno or target not in MODULES:
                    continue
                names = [a.name for a in node.names if a.name.startswith("_")
                         and f"{target}.{a.name}" not in MODULES]
                if names and unit(target) != unit(name) and \
                        not target.rsplit(".", 1)[-1].startswith("_"):
                    private.append(f"{path.relative_to(ROOT)}:{line} imports {names} "
                                   f"from {target}")
    assert not private, "private names imported across packages:\n" + "\n".join(private)


def test_every_labkit_import_names_a_module_that_exists():
    """A relative import one dot short (``from .plots`` inside ``labkit.sim``) fails here,
    not first in the one function that runs it."""
    missing = [f"{MODULES[name].relative_to(ROOT)}:{line} imports {target}"
               for name, imports in GRAPH.items() for target, _, line in imports
               if target not in MODULES]
    assert not missing, "imports of modules that do not exist:\n" + "\n".join(missing)


def _package_of(module: str) -> str:
    """The folder a module lies in (a package's own ``__init__`` lies in the package)."""
    return module if MODULES[module].name == "__init__.py" else module.rsplit(".", 1)[0]


def _private(module: str) -> bool:
    return any(part.startswith("_") for part in module.split(".")[1:])


def test_no_module_imports_another_packages_private_module():
    """A package's ``_module`` is its own: the others import the package's public names.
    ``labkit._base`` is the exception: the private base every layer builds on."""
    reach = [f"{MODULES[name].relative_to(ROOT)}:{line} imports {target}"
             for name, imports in GRAPH.items() for target, _, line in imports
             if target in MODULES and _private(target) and not target.startswith("labkit._base")
             and _package_of(target) != _package_of(name)
             and not _package_of(name).startswith(_package_of(target) + ".")]
    assert not reach, "private modules imported from another package:\n" + "\n".join(reach)


#: ARCHITECTURE.md's table, as ``| N — title | `unit`, `unit` | what they hold |`` rows.
_TABLE_ROW = re.compile(r"^\| (\d) — [^|]+\| ([^|]+)\|", re.M)


def test_architecture_md_lists_the_layers_this_test_checks():
    text = (ROOT / "ARCHITECTURE.md").read_text(encoding="utf-8")
    rows = {int(n): set(re.findall(r"`(labkit[\w.]*)`", units))
            for n, units in _TABLE_ROW.findall(text)}
    assert rows == dict(enumerate(LAYERS)), (
        "ARCHITECTURE.md's layer table and LAYERS differ: " +
        "; ".join(f"layer {i}: {sorted(rows.get(i, set()) ^ layer)}"
                  for i, layer in enumerate(LAYERS) if rows.get(i) != layer))


def test_every_folder_and_module_of_labkit_is_one_unit_of_one_layer():
    """The tree is the architecture: each entry of ``labkit/`` (a folder or a module) is a
    unit of exactly one layer, and every unit of the layers exists."""
    entries = {f"labkit.{p.stem}" for p in PACKAGE.iterdir()
               if (p.suffix == ".py" and p.stem != "__init__")
               or (p.is_dir() and (p / "__init__.py").exists())} | {"labkit"}
    units = [u for layer in LAYERS for u in layer]
    assert len(units) == len(set(units)), "a unit is in two layers"
    assert entries == set(units), (f"in labkit/ but in no layer: {sorted(entries - set(units))}; "
                                   f"in a layer but not in labkit/: {sorted(set(units) - entries)}")


def _test_module_of(path: Path) -> Path:
    """``labkit/a/_b.py`` → ``tests/a/test_b.py`` (a private module's tests drop its ``_``)."""
    rel = path.relative_to(PACKAGE)
    return ROOT.joinpath("tests", *rel.parts[:-1], f"test_{rel.stem.lstrip('_')}.py")


def test_every_module_has_its_test_module():
    """python-control's habit, on labkit's tree: ``labkit/sim/_loop.py`` is tested in
    ``tests/sim/test_loop.py``; the cross-cutting suites are in ``tests/system/``. A package's
    ``__init__`` only names what its modules define (tests/system/test_public_paths.py)."""
    missing = [f"{path.relative_to(ROOT)} → {_test_module_of(path).relative_to(ROOT)}"
               for name, path in sorted(MODULES.items()) if path.name != "__init__.py"
               and not _test_module_of(path).exists()]
    assert not missing, "modules without their test module:\n" + "\n".join(missing)


def test_every_test_module_outside_system_mirrors_a_module():
    """No stray test file: a test module beside the tree tests a module of that name (the
    issue's one module per module; a module may have more than one, ``test_<module>_<what>``)."""
    stems = {_test_module_of(path).relative_to(ROOT).with_suffix("").as_posix()
             for path in MODULES.values() if path.name != "__init__.py"}
    stray = []
    for test in sorted((ROOT / "tests").rglob("test_*.py")):
        rel = test.relative_to(ROOT).with_suffix("").as_posix()
        if rel.startswith("tests/system/"):
            continue
        if not any(rel == s or rel.startswith(s + "_") for s in stems):
            stray.append(rel)
    assert not stray, "test modules that mirror no module (move them to tests/system/):\n" + \
        "\n".join(stray)


# ---------------------------------------------------------------- one way to defer an import

#: The only places a labkit module imports a labkit module inside a function (ARCHITECTURE.md,
#: "Imports at the top"): (importer, function or None for any, imported modules, reason).
DEFERRED = [
    (None, None, {PLOTS}, "a result object's .plot(): the plots are a higher layer"),
    ("labkit.cli", None, {"labkit"},
     "the labkit command loads a subcommand's modules when it runs: --help stays light"),
    ("labkit.grading._checks", None,
     {"labkit.controllers", "labkit.sim", "labkit.analysis", "labkit.identify",
      "labkit.tuning", "labkit.rig"},
     "a check imports the layers it computes with when it runs: labkit.grading is what "
     "labkit --help, assign and collect load (0.25 s of CPU, 3.3 s with these at the top)"),
    ("labkit.grading._answers", None, {"labkit.identify", "labkit.tuning", "labkit.data"},
     "the decoders import the layers of what they rebuild, as the checks do"),
    ("labkit.grading._runner", "warm", {"labkit"},
     "warm() is the sandbox importing what every submission imports, before its first cell"),
]


def _within(module: str, prefixes: set[str]) -> bool:
    return any(module == p or module.startswith(p + ".") for p in prefixes)


def _deferrals(name: str, tree: ast.Module, is_package: bool = False) -> tuple[list[str],
                                                                             set[int]]:
    """What in module ``name`` breaks the one mechanism — a labkit import inside a function
    that :data:`DEFERRED` does not list, anything lazy, a module ``__getattr__``,
    python-control imported otherwise than ``import control as ct`` — and which entries of
    DEFERRED its imports inside functions use."""
    package = name if is_package else name.rsplit(".", 1)[0]
    problems: list[str] = []
    used: set[int] = set()

    def resolve(node: ast.ImportFrom) -> list[str]:
        if node.level:
            base = package.split(".")[:len(package.split(".")) - node.level + 1]
            target = ".".join(base + ([node.module] if node.module else []))
        else:
            target = node.module or ""
        return [f"{target}.{a.name}" if f"{target}.{a.name}" in MODULES else target
                for a in node.names]

    def visit(node: ast.AST, function: str | None) -> None:
        for child in ast.iter_child_nodes(node):
            where = f"{name}:{getattr(child, 'lineno', '?')}"
            if isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef):
                if child.name == "__getattr__" and function is None and \
                        child in tree.body:
                    problems.append(f"{where} a module __getattr__ (names loaded on first use)")
                visit(child, child.name)
                continue
            if isinstance(child, ast.Import | ast.ImportFrom):
                if isinstance(child, ast.Import):
                    targets = [a.name for a in child.names]
                    for a in child.names:
                        if a.name.split(".")[0] == "control" and \
                                (a.name != "control" or a.asname != "ct"):
                            problems.append(f"{where} import {a.name}"
                                            f"{' as ' + a.asname if a.asname else ''}: "
                                            "python-control is imported as `import control as ct`")
                else:
                    targets = resolve(child)
                    if (child.module or "").split(".")[0] == "control" and not child.level:
                        problems.append(f"{where} from {child.module} import …: python-control "
                                        "is imported as `import control as ct`")
                names = [a.name for a in child.names] + targets
                if any("lazy" in n.lower() for n in names):
                    problems.append(f"{where} imports {', '.join(names)}: a lazy import "
                                    "(import where it is used instead)")
                for target in targets:
                    if function is None or target.split(".")[0] != "labkit":
                        continue
                    allowed = {i for i, (importer, fn, modules, _) in enumerate(DEFERRED)
                               if importer in (None, name) and fn in (None, function)
                               and _within(target, modules)}
                    used.update(allowed)
                    if not allowed:
                        problems.append(f"{where} imports {target} inside {function}(): "
                                        "import it at the top (or list why not in DEFERRED)")
                continue
            visit(child, function)

    visit(tree, None)
    return problems, used


def _deferral_problems(name: str, source: str) -> list[str]:
    return _deferrals(name, ast.parse(source))[0]


DEFERRALS = {name: _deferrals(name, TREES[name], path.name == "__init__.py")
             for name, path in MODULES.items()}


def test_imports_are_deferred_one_way_only():
    """labkit modules are imported at the top (but for DEFERRED); no lazy loader, no module
    __getattr__; python-control is always ``import control as ct``, in a function where a
    light entry point must not pay for it (tests/system/test_first_run.py)."""
    assert not [n for n in MODULES if "lazy" in n], "a lazy-import module is back"
    problems = [p for found, _ in DEFERRALS.values() for p in found]
    assert not problems, "more than one way to defer an import:\n" + "\n".join(problems)


def test_every_deferred_exception_is_still_needed():
    """An exception nobody uses any more is removed from DEFERRED (and ARCHITECTURE.md)."""
    used = set().union(*(u for _, u in DEFERRALS.values()))
    assert used == set(range(len(DEFERRED))), \
        [DEFERRED[i][3] for i in set(range(len(DEFERRED))) - used]


def test_the_checker_sees_each_other_way_of_deferring():
    planted = (
        "import control\n"
        "from control import tf\n"
        "import control.matlab as ml\n"
        "from .._base.lazy import lazy_module\n"
        "ct = lazy_module('control')\n"
        "def __getattr__(name):\n"
        "    from . import _dcmotor\n"
        "    return getattr(_dcmotor, name)\n"
        "class Motor:\n"
        "    def tf(self):\n"
        "        from ..sim import closed_loop\n"
        "        import control as ct\n"
        "        return ct.tf([1], [1, 1])\n"
        "    def plot(self):\n"
        "        from ..plots import figure\n"
        "        return figure()\n")
    problems = _deferral_problems("labkit.models._planted", planted)
    found = "\n".join(problems)
    assert "_planted:1 import control:" in found
    assert "_planted:2 from control import" in found
    assert "_planted:3 import control.matlab as ml" in found
    assert "_planted:4 imports lazy_module" in found
    assert "_planted:6 a module __getattr__" in found
    assert "_planted:7 imports labkit.models._dcmotor inside __getattr__()" in found
    assert "_planted:11 imports labkit.sim inside tf()" in found
    assert len(problems) == 7, found   # the function's `import control as ct` and .plot() pass
    # the listed exceptions hold only where they are listed
    assert _deferral_problems("labkit.grading._checks", "def f():\n    from ..sim import x\n") \
        == []
    assert _deferral_problems("labkit.grading._checks", "def f():\n    from ..report import x"
                              "\n") != []
    assert _deferral_problems("labkit.grading._runner", "def run():\n    import labkit.sim\n") \
        != []


def test_every_file_conftest_runs_first_exists():
    """A file moved or renamed would silently lose its place at the head of make test's
    queue (conftest.py's longest-first order) and run last."""
    import conftest

    missing = [path for path in conftest._LONGEST_FIRST if not (ROOT / path).is_file()]
    assert not missing, f"conftest._LONGEST_FIRST names files that are not there: {missing}"
