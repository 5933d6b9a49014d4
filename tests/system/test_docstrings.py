"""Every public callable documents each of its parameters by name, and what it returns (numpydoc).

Public means: named in the ``__all__`` of a module none of whose dotted path's parts starts with
an underscore (the one public path of a name the facades re-export from their private modules).
A public name is a function, or a class: its constructor, and its public methods (``__call__``
too; properties are not), those it inherits from labkit's private bases included.

* A docstring has a ``Parameters`` section if the callable takes any argument, and a ``Returns``
  (or ``Yields``) section unless it is annotated ``-> None``.
* As python-control's ``docstrings_test.py`` checks with numpydoc's ``docscrape``: every
  parameter of the signature but ``self`` and ``cls`` is an entry of ``Parameters`` (or ``Other
  Parameters``), ``*args`` and ``**kwargs`` as the code names them (``**options``); and no entry
  names a parameter the signature lacks. ``t, r, y : array`` documents each of the three. A class
  documents its constructor in its own docstring or its ``__init__``'s; a dataclass or named
  tuple may document its fields as ``Attributes``, which they are too.
* The examples in docstrings run.

The sections are read by :func:`_entries` below, not by numpydoc: numpydoc requires Sphinx,
which brings eleven packages more, and environment.txt would put all of them on every student's
laptop for the fifteen lines that read an entry's names. It reads them as numpydoc's
``docscrape`` does (the same names from every section of labkit's docstrings, when it was
written): a section starts at a title underlined with at least as many dashes, an entry is a
line at the section's own indentation, and its names are what comes before `` : ``, split at
commas.
"""

from __future__ import annotations

import dataclasses
import doctest
import importlib
import inspect
import pkgutil
import sys
import types

import pytest

import labkit

MODULES = sorted(m.name for m in pkgutil.walk_packages(labkit.__path__, "labkit.")
                 if not any(part.startswith("_") for part in m.name.split(".")))

# What the check cannot match by name, each with its reason: "module:qualname" → {parameter
# name as the check reports it → why}. Keep it short: fix the docstring wherever you can.
EXCEPTIONS: dict[str, dict[str, str]] = {}


def _ours(obj) -> bool:
    return (getattr(obj, "__module__", None) or "").split(".")[0] == "labkit"


def _public_objects(module):
    """The functions and classes of labkit that ``module.__all__`` names, once each."""
    seen = set()
    for name in getattr(module, "__all__", []):
        obj = getattr(module, name, None)
        if (inspect.isfunction(obj) or inspect.isclass(obj)) and _ours(obj) and \
                id(obj) not in seen:
            seen.add(id(obj))
            yield name, obj


def _methods(cls):
    """A class's public methods (and ``__call__``), its labkit bases' included, as resolved."""
    resolved = set()
    for klass in cls.__mro__:
        if not _ours(klass):
            continue
        for attr, member in vars(klass).items():
            if attr in resolved:
                continue
            resolved.add(attr)
            if isinstance(member, staticmethod | classmethod):
                member = member.__func__
            if inspect.isfunction(member) and (not attr.startswith("_") or attr == "__call__"):
                yield attr, member


def _constructor(cls):
    """The class that defines ``cls``'s ``__init__`` or ``__new__``, if it is one of labkit's."""
    for klass in cls.__mro__:
        if "__init__" in vars(klass) or "__new__" in vars(klass):
            return klass if _ours(klass) else None
    return None


def _public_callables(module):
    """``(qualname, function)`` for every public function and method of ``module``."""
    for name, obj in _public_objects(module):
        if inspect.isfunction(obj):
            yield name, obj
        else:
            for attr, member in _methods(obj):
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


# ------------------------------------------------------------ parameters by name
def _entries(doc: str | None, sections: tuple[str, ...]) -> list[str]:
    """The names the entries of ``sections`` of a numpydoc docstring document, in order."""
    lines = inspect.cleandoc(doc or "").splitlines()
    names, section, indent = [], None, 0
    for i, line in enumerate(lines):
        title, below = line.strip(), lines[i + 1].strip() if i + 1 < len(lines) else ""
        if title and below.startswith("-" * len(title)) and set(below) == {"-"}:
            section, indent = title, len(line) - len(line.lstrip())
            continue
        if section not in sections or not title or set(title) == {"-"}:
            continue
        if len(line) - len(line.lstrip()) == indent:
            header = title.split(" : ", 1)[0]
            names += [n.strip().replace("\\", "") for n in header.split(",") if n.strip()]
    return names


def _signature_names(sig: inspect.Signature) -> list[str]:
    star = {inspect.Parameter.VAR_POSITIONAL: "*", inspect.Parameter.VAR_KEYWORD: "**"}
    return [star.get(p.kind, "") + p.name for p in sig.parameters.values()
            if p.name not in ("self", "cls")]


def _mismatches(sig: inspect.Signature, docs, fields=()) -> list[str]:
    """What ``docs`` leave undocumented of ``sig`` (``fields``' Attributes counting), and what
    they name beyond it."""
    names = [n for doc in docs for n in _entries(doc, ("Parameters", "Other Parameters"))]
    attributes = [n for doc in fields for n in _entries(doc, ("Attributes",))]
    wanted = _signature_names(sig)
    problems = [f"undocumented parameter {n!r}" for n in wanted
                if n not in names and n not in attributes]
    problems += [f"documented parameter {n!r} is not in the signature {sig}" for n in names
                 if n not in wanted]
    problems += [f"{n!r} documented twice" for n in sorted(set(names)) if names.count(n) > 1]
    return problems


def _parameter_checks(module):
    """``(qualname, signature, docstrings, docstrings whose Attributes count)`` of each public
    callable: a generated constructor's fields (a dataclass's, a named tuple's) may be
    documented as the Attributes of the class that declares them, or of a subclass."""
    for name, obj in _public_objects(module):
        if inspect.isfunction(obj):
            yield name, inspect.signature(obj), [inspect.getdoc(obj)], ()
            continue
        klass = _constructor(obj)
        if klass is not None:
            init = vars(klass).get("__init__")
            # the class's own docstring: inspect.getdoc would give a base's to a class without
            docs = [obj.__doc__] + ([init.__doc__] if inspect.isfunction(init) else [])
            generated = dataclasses.is_dataclass(obj) or hasattr(obj, "_fields")
            fields = [c.__doc__ for c in obj.__mro__ if _ours(c)] if generated else ()
            yield name, inspect.signature(obj), docs, fields
        for attr, member in _methods(obj):
            yield f"{name}.{attr}", inspect.signature(member), [inspect.getdoc(member)], ()


def _parameter_gaps(module) -> list[str]:
    gaps = []
    for qual, sig, docs, fields in _parameter_checks(module):
        skip = EXCEPTIONS.get(f"{module.__name__}:{qual}", {})
        gaps += [f"{module.__name__}.{qual}: {problem}"
                 for problem in _mismatches(sig, docs, fields)
                 if not any(repr(n) in problem for n in skip)]
    return gaps


@pytest.mark.parametrize("name", MODULES)
def test_public_callables_have_numpydoc_parameters_and_returns(name):
    module = importlib.import_module(name)
    gaps = [f"{name}.{qual}: no {' or '.join(missing)}"
            for qual, func in _public_callables(module) if (missing := _missing(func))]
    assert not gaps, "undocumented:\n" + "\n".join(gaps)


@pytest.mark.parametrize("name", MODULES)
def test_every_parameter_documented_by_name(name):
    gaps = _parameter_gaps(importlib.import_module(name))
    assert not gaps, "parameters and docstrings disagree:\n" + "\n".join(gaps)


def test_exceptions_still_needed():
    """Each exception names a public callable whose docstring still disagrees on that name."""
    for key, names in EXCEPTIONS.items():
        module_name, qual = key.split(":")
        assert module_name in MODULES, f"{key}: no public module {module_name}"
        problems = [problem for q, sig, docs, fields in
                    _parameter_checks(importlib.import_module(module_name)) if q == qual
                    for problem in _mismatches(sig, docs, fields)]
        for n, why in names.items():
            assert why, f"{key}: say why {n!r} cannot be documented"
            assert any(repr(n) in p for p in problems), f"{key}: {n!r} needs no exception now"


# --------------------------------------------- the check fails on a planted violation
def _planted_module() -> types.ModuleType:
    """A public module of labkit's with one violation of each kind, and the forms that pass."""
    module = types.ModuleType("labkit.planted")

    def undocumented(t, r, y, gain=1.0):
        """A step's error.

        Parameters
        ----------
        t, r, y : numpy.ndarray
            Time (s), reference and output (rad/s).

        Returns
        -------
        numpy.ndarray
            ``r - y`` (rad/s).
        """
        return r - y

    def stale(t, *args, **options):
        """Forwards its arguments.

        Parameters
        ----------
        t : float
            Time (s).
        *args
            Positional arguments.
        **options
            Keyword arguments.
        dt : float
            The step (s), a parameter the function no longer takes.

        Returns
        -------
        tuple
            ``args``.
        """
        return args

    def twice(x):
        """Its argument.

        Parameters
        ----------
        x : float
            The value (V).
        x : float
            The same, again.

        Returns
        -------
        float
            ``x`` (V).
        """
        return x

    def unstarred(*args, **kwargs):
        """Forwards its arguments.

        Parameters
        ----------
        args
            Positional arguments, named without the star.
        kwargs
            Keyword arguments, named without the stars.

        Returns
        -------
        tuple
            ``args``.
        """
        return args

    def documented(t, r, y, *args, gain=1.0, **kwargs):
        """Every form the check reads.

        Parameters
        ----------
        t, r, y : numpy.ndarray
            Time (s), reference and output (rad/s).
        *args : float
            More signals.
        gain : float, default 1.0
            Gain (V/(rad/s)).

        Other Parameters
        ----------------
        \\*\\*kwargs
            Passed on.

        Returns
        -------
        numpy.ndarray
            The error (rad/s).
        """
        return r - y

    class Motor:
        """A motor.

        Parameters
        ----------
        R : float
            Resistance (Ω).
        """

        def __init__(self, R, L):
            self.R, self.L = R, L

        def step(self, u, dt):
            """One step.

            Parameters
            ----------
            u : float
                Voltage (V).

            Returns
            -------
            float
                Speed (rad/s).
            """
            return u

    class Documented:
        """A motor whose constructor is documented in ``__init__``."""

        def __init__(self, R, L):
            """Set it up.

            Parameters
            ----------
            R : float
                Resistance (Ω).
            L : float
                Inductance (H).
            """
            self.R, self.L = R, L

    @dataclasses.dataclass
    class Gains:
        """Fields documented as attributes.

        Attributes
        ----------
        kp, ki : float
            Gains.
        """

        kp: float
        ki: float

    for obj in (undocumented, stale, twice, unstarred, documented, Motor, Documented, Gains):
        obj.__module__ = module.__name__
        setattr(module, obj.__name__, obj)
    module.__all__ = ["undocumented", "stale", "twice", "unstarred", "documented", "Motor",
                      "Documented", "Gains"]
    return module


def test_planted_violations_fail():
    gaps = _parameter_gaps(_planted_module())
    assert sorted(gaps) == sorted([
        "labkit.planted.undocumented: undocumented parameter 'gain'",
        "labkit.planted.stale: documented parameter 'dt' is not in the signature "
        "(t, *args, **options)",
        "labkit.planted.twice: 'x' documented twice",
        "labkit.planted.unstarred: undocumented parameter '*args'",
        "labkit.planted.unstarred: undocumented parameter '**kwargs'",
        "labkit.planted.unstarred: documented parameter 'args' is not in the signature "
        "(*args, **kwargs)",
        "labkit.planted.unstarred: documented parameter 'kwargs' is not in the signature "
        "(*args, **kwargs)",
        "labkit.planted.Motor: undocumented parameter 'L'",
        "labkit.planted.Motor.step: undocumented parameter 'dt'",
    ]), "\n".join(gaps)


def test_planted_violation_fails_the_module_test(monkeypatch):
    """The test itself, not only its helper, fails on a module with an undocumented parameter."""
    module = _planted_module()
    monkeypatch.setitem(sys.modules, module.__name__, module)
    with pytest.raises(AssertionError, match="undocumented parameter 'gain'"):
        test_every_parameter_documented_by_name(module.__name__)


# ------------------------------------------------------------------ examples
def _example_tests(module):
    """The doctests of ``module``'s public names (wherever they are defined) and its own."""
    finder = doctest.DocTestFinder(exclude_empty=True)
    yield from (t for t in finder.find(module, module.__name__, globs=vars(module).copy())
                if t.name == module.__name__ or not t.name.split(".")[-1].startswith("_"))
    for name, obj in _public_objects(module):
        if obj.__module__ == module.__name__:
            continue  # found above
        home = sys.modules[obj.__module__]
        for test in finder.find(obj, f"{module.__name__}.{name}", module=home,
                                globs=vars(home).copy()):
            if not test.name.split(".")[-1].startswith("_") or test.name.endswith("__call__"):
                yield test


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples_run(name):
    module = importlib.import_module(name)
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    for test in _example_tests(module):
        runner.run(test)
    result = runner.summarize(verbose=False)
    assert result.failed == 0, f"{result.failed} docstring example(s) of {name} failed"
