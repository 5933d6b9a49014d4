"""Every public function and method documents its parameters and what it returns (numpydoc).

Public means: named in a module's ``__all__`` (a function, or a class whose own public methods
are checked), in a module whose name has no leading underscore. A docstring passes when it has
a ``Parameters`` section if the callable takes any argument, and a ``Returns`` (or ``Yields``)
section unless it is annotated ``-> None``. The examples in docstrings run too.
"""

from __future__ import annotations

import doctest
import importlib
import inspect
import pkgutil

import pytest

import labkit

MODULES = sorted(m.name for m in pkgutil.walk_packages(labkit.__path__, "labkit.")
                 if not any(part.startswith("_") for part in m.name.split(".")))


def _public_callables(module):
    seen = set()
    for name in getattr(module, "__all__", []):
        obj = getattr(module, name, None)
        if inspect.isfunction(obj) and obj.__module__ == module.__name__:
            yield name, obj
        elif inspect.isclass(obj) and obj.__module__ == module.__name__:
            for attr, member in vars(obj).items():
                if isinstance(member, staticmethod | classmethod):
                    member = member.__func__
                if inspect.isfunction(member) and not attr.startswith("_") and \
                        id(member) not in seen:
                    seen.add(id(member))
                    yield f"{name}.{attr}", member


def _missing(func) -> list[str]:
    doc = inspect.getdoc(func) or ""
    sig = inspect.signature(func)
    params = [p for p in sig.parameters if p not in ("self", "cls")]
    missing = []
    if params and "Parameters\n----------" not in doc:
        missing.append("Parameters")
    returns_none = sig.return_annotation in (None, "None")
    if not returns_none and "Returns\n-------" not in doc and "Yields\n------" not in doc:
        missing.append("Returns")
    return missing


@pytest.mark.parametrize("name", MODULES)
def test_public_callables_have_numpydoc_parameters_and_returns(name):
    module = importlib.import_module(name)
    gaps = [f"{name}.{qual}: no {' or '.join(missing)}"
            for qual, func in _public_callables(module) if (missing := _missing(func))]
    assert not gaps, "undocumented:\n" + "\n".join(gaps)


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples_run(name):
    module = importlib.import_module(name)
    finder = doctest.DocTestFinder(exclude_empty=True)
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    for test in finder.find(module, name, globs=vars(module).copy()):
        if test.name.split(".")[-1].startswith("_") and test.name != name:
            continue
        runner.run(test)
    result = runner.summarize(verbose=False)
    assert result.failed == 0, f"{result.failed} docstring example(s) of {name} failed"
