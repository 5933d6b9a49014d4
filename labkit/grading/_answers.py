"""Answers as data: what crosses from a student's sandbox to the grader.

The grader never runs a check inside the student's process and never unpickles anything from
it. The sandboxed runner (:mod:`labkit.grading._runner`) turns each answer the checks name into
plain JSON with :func:`encode`; the grader rebuilds it with :func:`decode`, which makes only
numbers, strings, numpy arrays, python-control transfer functions and state-space systems,
labkit datasets, controllers, gains, state-feedback laws, models and optimiser results — each
from its numbers, through its own constructor (which checks them). Code never crosses: a
labkit model is its coefficients, re-simulated by labkit in the grader; a student's own class
is only its type's name (:class:`Unreadable`); a function is a :class:`FunctionAnswer` whose
calls were made in the sandbox, on inputs the grader chose.

Forging this data gains nothing: it only sets the student's own answers, which the checks
then verify by computing.
"""

from __future__ import annotations

import ast
import base64
import builtins
import dataclasses
import importlib
import json
import math

import numpy as np

from ..errors import AnswerError

# The decoders import python-control and the layers of the objects they rebuild (identify,
# tuning, data) where they run, as the checks do (._checks says why).

__all__: list[str] = []

MAX_ITEMS = 10_000          # entries of one list, tuple or dict
MAX_ELEMENTS = 2_000_000    # elements of one array
MAX_DEPTH = 20
MAX_ORDER = 100             # coefficients of a model's polynomial
_DTYPES = {"<f8", "<f4", "<i8", "<i4", "<c16", "|b1", "<u8", "<u4", "|u1", "|i1"}


class Unreadable:
    """An answer the grader cannot rebuild from data (a student's own class, a file handle …).

    Checks treat it as a wrong answer of that type: it has no attributes, is not a number and
    cannot be called.
    """

    def __init__(self, type_name: str, why: str = "") -> None:
        self.type_name, self.why = str(type_name)[:80], str(why)[:200]

    def __repr__(self) -> str:
        return f"<a {self.type_name}{': ' + self.why if self.why else ''}>"


class CallsNeeded(BaseException):
    """Raised by a :class:`FunctionAnswer` without outputs yet: the check must be run again
    after its calls (:attr:`FunctionAnswer.needed`) were made in the sandbox. A
    BaseException, so that a check's ``except Exception`` does not take it for a wrong
    answer."""


class FunctionAnswer:
    """A student's function, called in the sandbox on the grader's inputs.

    First, with no outputs, :meth:`call_each` records the calls a check needs and raises
    :class:`CallsNeeded`; the grader makes them in the sandbox, then builds the answer again
    with their outcomes, and the check reads them in order.
    """

    def __init__(self, name: str, outcomes: dict[str, tuple[object, str]] | None = None):
        self.__name__ = str(name)
        self.needed: list[tuple] = []
        self._outcomes = outcomes

    def __call__(self, *args):
        raise TypeError(f"{self.__name__} ran in the student's sandbox; the grader reads its "
                        "outputs through call_each")

    def call_each(self, calls: list[tuple]) -> list[tuple[object, str]]:
        """The outcomes of the student's function on ``calls``, as made in the sandbox.

        Parameters
        ----------
        calls : list of tuple
            The argument tuples of the calls, in order.

        Returns
        -------
        list of (object, str)
            ``(output, "")`` or ``(None, why it failed)`` per call; a call the sandbox did not
            make, or that did not return there, fails with :data:`NOT_CALLED`.

        Raises
        ------
        CallsNeeded
            When built without outcomes: the calls are recorded in :attr:`needed` first.
        """
        if self._outcomes is None:
            self.needed.extend(calls)
            raise CallsNeeded(self.__name__)
        out = []
        for args in calls:
            key = call_key(args)
            out.append(self._outcomes.get(key, (None, NOT_CALLED)))
        return out


#: A call's outcome that is no exception of the student's code (a check says it as it is).
NOT_CALLED = "was not answered in the sandbox: the notebook stopped before this call returned"
SHARE_USED = "used its CPU share: stopped"


def call_key(args: tuple) -> str:
    """A stable key of one call's arguments (their encoding)."""
    return json.dumps(encode(tuple(args)), sort_keys=True)


# ---------------------------------------------------------------------------- encode
# (runs in the sandbox, on whatever the student's names hold)

def encode(value, depth: int = 0) -> dict:
    """The JSON-able form of ``value`` (see the module docstring); never raises on odd input:
    what cannot be data becomes ``{"t": "other", "type": …}``.

    Parameters
    ----------
    value : object
        Any answer: numbers, strings, containers, numpy arrays, the labkit and
        python-control objects the grader rebuilds, functions, anything else.
    depth : int
        Nesting depth of ``value`` (internal: beyond ``MAX_DEPTH`` it is "other").

    Returns
    -------
    dict
        The encoding, with its kind under ``"t"``; lists and dicts are cut at
        ``MAX_ITEMS`` entries, strings at 10 000 characters.
    """
    try:
        return _encode(value, depth)
    except Exception as exc:  # a student's object whose attributes raise, say
        return {"t": "other", "type": type(value).__name__, "why": f"{type(exc).__name__}"}


def _float(x) -> str:
    return repr(float(x))


def _encode(value, depth: int) -> dict:
    if depth > MAX_DEPTH:
        return {"t": "other", "type": type(value).__name__, "why": "nested too deep"}
    kind = type(value)
    if value is None:
        return {"t": "none"}
    if kind is bool or isinstance(value, np.bool_):
        return {"t": "bool", "v": bool(value)}
    if kind is int or isinstance(value, np.integer):
        return {"t": "int", "v": str(int(value))[:400]}
    if kind is float or isinstance(value, np.floating):
        return {"t": "float", "v": _float(value)}
    if kind is complex or isinstance(value, np.complexfloating):
        return {"t": "complex", "re": _float(value.real), "im": _float(value.imag)}
    if kind is str:
        return {"t": "str", "v": value[:10_000]}
    if kind in (list, tuple):
        return {"t": kind.__name__, "v": [_encode(v, depth + 1) for v in value[:MAX_ITEMS]]}
    if kind is dict:
        items = list(value.items())[:MAX_ITEMS]
        return {"t": "dict", "k": [_encode(k, depth + 1) for k, _ in items],
                "v": [_encode(v, depth + 1) for _, v in items]}
    if kind is np.ndarray:
        return _array(value)
    known = _kind_of(kind) if kind.__module__.split(".")[0] in ("labkit", "control") else None
    if known is not None:
        name, (fields, _) = known
        return {"t": "labkit", "class": name,
                "fields": {k: _encode(v, depth + 1) for k, v in fields(value).items()}}
    if callable(value) and hasattr(value, "__code__"):
        return {"t": "function", "name": getattr(value, "__name__", "function")}
    return {"t": "other", "type": kind.__name__}


def _array(a: np.ndarray) -> dict:
    if a.dtype.str not in _DTYPES:
        return {"t": "other", "type": f"array of {a.dtype}"}
    if a.size > MAX_ELEMENTS:
        return {"t": "other", "type": "array", "why": f"{a.size} elements: too large"}
    a = np.ascontiguousarray(a)
    return {"t": "array", "dtype": a.dtype.str, "shape": list(a.shape),
            "b64": base64.b64encode(a.tobytes()).decode("ascii")}


# ---------------------------------------------------------------------------- decode
# (runs in the grader, on data the sandbox printed: validate everything)

def decode(data, depth: int = 0):
    """The value an encoded answer stands for; :class:`Unreadable` where it cannot be one.

    Parameters
    ----------
    data : dict
        An encoding made by :func:`encode` (read back from JSON; untrusted).
    depth : int
        Nesting depth (internal: deeper than ``MAX_DEPTH + 2`` is refused).

    Returns
    -------
    object
        None, bool, int, float, complex, str, list, tuple, dict, numpy array, a rebuilt
        labkit or python-control object, a :class:`FunctionAnswer` without outputs, or
        :class:`Unreadable`.

    Raises
    ------
    AnswerError
        Only for data that is not an encoding at all (the runner never writes that).
    """
    if depth > MAX_DEPTH + 2 or not isinstance(data, dict):
        raise AnswerError("not an encoded answer")
    t = data.get("t")
    if t == "none":
        return None
    if t == "bool":
        return bool(data["v"])
    if t == "int":
        return int(str(data["v"])[:400])
    if t == "float":
        return float(str(data["v"]))
    if t == "complex":
        return complex(float(str(data["re"])), float(str(data["im"])))
    if t == "str":
        return str(data["v"])[:10_000]
    if t in ("list", "tuple"):
        items = [decode(v, depth + 1) for v in list(data["v"])[:MAX_ITEMS]]
        return items if t == "list" else tuple(items)
    if t == "dict":
        keys = [decode(k, depth + 1) for k in list(data["k"])[:MAX_ITEMS]]
        values = [decode(v, depth + 1) for v in list(data["v"])[:MAX_ITEMS]]
        try:
            return dict(zip(keys, values, strict=True))
        except (TypeError, ValueError):
            return Unreadable("dict", "keys that are not hashable")
    if t == "array":
        return _unarray(data)
    if t == "labkit":
        name = str(data.get("class"))
        maker = next((m for key, (_, m) in _KINDS.items() if key.rsplit(".", 1)[1] == name),
                     None)
        if maker is None:
            return Unreadable(name, "not a labkit object the grader rebuilds")
        fields = {str(k): decode(v, depth + 1) for k, v in dict(data["fields"]).items()}
        try:
            return maker(fields)
        except Exception as exc:  # its numbers fail the constructor's own checks
            return Unreadable(name, f"its parameters are not valid: {exc}"[:200])
    if t == "function":
        return FunctionAnswer(str(data.get("name", "function"))[:80])
    if t == "other":
        return Unreadable(str(data.get("type", "object")), str(data.get("why", "")))
    raise AnswerError(f"unknown answer kind {t!r}")


def _unarray(data: dict) -> np.ndarray:
    dtype = str(data["dtype"])
    if dtype not in _DTYPES:
        raise AnswerError(f"array dtype {dtype!r}")
    shape = tuple(int(n) for n in data["shape"])
    if len(shape) > 8 or any(n < 0 for n in shape) or math.prod(shape) > MAX_ELEMENTS:
        raise AnswerError(f"array shape {shape}")
    raw = base64.b64decode(str(data["b64"]), validate=True)
    if len(raw) != math.prod(shape) * np.dtype(dtype).itemsize:
        raise AnswerError(f"array of {len(raw)} bytes for shape {shape} of {dtype}")
    return np.frombuffer(raw, dtype=np.dtype(dtype)).reshape(shape).copy()


# ---------------------------------------------------------------------------- labkit kinds
# class path → (its fields as a dict, rebuild from the decoded fields)

def _fields(obj) -> dict:
    return {f.name: getattr(obj, f.name) for f in dataclasses.fields(obj)}


def _coefficients(*names):
    def check(fields: dict) -> dict:
        for name in names:
            value = np.asarray(fields[name], dtype=float)
            if value.ndim != 1 or value.size > MAX_ORDER + 1:
                raise AnswerError(f"{name} must be at most {MAX_ORDER + 1} numbers")
        return fields
    return check


def _make_tf(f):
    import control as ct

    _coefficients("num", "den")(f)
    return ct.tf(np.asarray(f["num"], float), np.asarray(f["den"], float), f["dt"])


def _make_ss(f):
    import control as ct

    if np.asarray(f["A"]).size > MAX_ORDER ** 2:
        raise AnswerError(f"A is larger than {MAX_ORDER} × {MAX_ORDER}")
    return ct.ss(f["A"], f["B"], f["C"], f["D"], f["dt"])


def _tf_fields(g) -> dict:
    if g.ninputs != 1 or g.noutputs != 1:
        raise TypeError("only one-input one-output transfer functions")
    return {"num": np.asarray(g.num[0][0], float), "den": np.asarray(g.den[0][0], float),
            "dt": g.dt}


def _make_arx(f):
    _coefficients("a", "b")(f)
    from ..identify import ARXModel

    return ARXModel(f["a"], f["b"], f["nk"], f["Ts"], units=f["units"])


def _make_tfmodel(f):
    _coefficients("num", "den")(f)
    from ..identify import TFModel

    return TFModel(f["num"], f["den"], delay=f["delay"], Ts=f["Ts"], initial=f["initial"],
                   units=f["units"])


def _make_narx(f):
    from ..identify import NARXModel

    if len(f["terms"]) > MAX_ORDER:
        raise AnswerError(f"more than {MAX_ORDER} terms")
    return NARXModel(list(f["terms"]), f["theta"], max_lag=f["max_lag"], Ts=f["Ts"])


def _make_optim(f):
    from ..tuning import OptimResult

    settings = f["settings"] if isinstance(f["settings"], dict) else {}
    return OptimResult(np.asarray(f["x"], float), float(f["cost"]), {}, int(f["evaluations"]),
                       int(f["seed"]), str(f["message"]), str(f["method"]), settings)


def _make_feedback(f):
    gains = np.asarray(f["K"], dtype=float)
    if gains.ndim != 1 or gains.size > MAX_ORDER:
        raise AnswerError(f"K must be at most {MAX_ORDER} numbers")
    return _class("labkit.analysis.state_space.StateFeedback")(
        K=gains, ki=float(f["ki"]), nbar=float(f["nbar"]), dt=float(f["dt"]))


def _make_dataset(f):
    from ..data import Dataset

    return Dataset(**{k: f[k] for k in ("t", "u", "y", "r", "units", "name")})


def _constructor(cls_path: str):
    """Rebuild a dataclass or named tuple by calling the class with its fields."""
    return lambda fields: _class(cls_path)(**fields)


def _class(path: str) -> type:
    module, name = path.rsplit(".", 1)
    return getattr(importlib.import_module(module), name)


# The kinds rebuilt from data: public import path of the class → (its fields as a dict,
# rebuild it from the decoded fields). Matched by the class itself, exactly (a subclass could
# override anything), and named on the wire by the class's own name.
_KINDS = {
    "control.TransferFunction": (_tf_fields, _make_tf),
    "control.StateSpace": (lambda g: {k: np.asarray(getattr(g, k), float)
                                      for k in "ABCD"} | {"dt": g.dt}, _make_ss),
    "labkit.controllers.PID": (_fields, _constructor("labkit.controllers.PID")),
    "labkit.controllers.NPID": (_fields, _constructor("labkit.controllers.NPID")),
    "labkit.controllers.Cascade": (_fields, _constructor("labkit.controllers.Cascade")),
    "labkit.tuning.PIDGains": (lambda g: g._asdict(), _constructor("labkit.tuning.PIDGains")),
    "labkit.tuning.OptimResult": (
        lambda r: {k: getattr(r, k) for k in ("x", "cost", "evaluations", "seed", "message",
                                              "method", "settings")}, _make_optim),
    "labkit.identify.ARXModel": (
        lambda m: {"a": m.a, "b": m.b, "nk": m.nk, "Ts": m.Ts, "units": m.units}, _make_arx),
    "labkit.identify.TFModel": (
        lambda m: {"num": m.num, "den": m.den, "delay": m.delay, "Ts": m.Ts,
                   "initial": m.initial, "units": m.units}, _make_tfmodel),
    "labkit.identify.NARXModel": (
        lambda m: {"terms": list(m.terms), "theta": m.theta, "max_lag": m.max_lag,
                   "Ts": m.Ts}, _make_narx),
    "labkit.analysis.state_space.StateFeedback": (
        lambda law: {k: getattr(law, k) for k in ("K", "ki", "nbar", "dt")}, _make_feedback),
    "labkit.data.Dataset": (
        lambda d: {k: getattr(d, k) for k in ("t", "u", "y", "r", "units", "name")},
        _make_dataset),
}
_BY_CLASS: dict[type, tuple[str, tuple]] = {}


def _kind_of(cls: type) -> tuple[str, tuple] | None:
    """``(wire name, (fields, make))`` of a class the grader rebuilds, else None."""
    if not _BY_CLASS:
        for path, entry in _KINDS.items():
            _BY_CLASS[_class(path)] = (path.rsplit(".", 1)[1], entry)
    return _BY_CLASS.get(cls)


# ---------------------------------------------------------------------------- names

def free_names(source: str) -> list[str]:
    """The names a check cell reads but does not bind itself (nor are builtins): the
    student's answers it checks.

    Parameters
    ----------
    source : str
        The cell's Python source.

    Returns
    -------
    list of str
        The names, in the order :func:`ast.walk` meets them, each once.

    Raises
    ------
    SyntaxError
        If ``source`` does not parse.

    Examples
    --------
    >>> free_names("from labkit.grading import check_close\\ncheck_close('q1', dc_gain, 2.0)")
    ['dc_gain']
    """
    tree = ast.parse(source)
    bound: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Name) and isinstance(node.ctx, (ast.Store, ast.Del)):
            bound.add(node.id)
        elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            bound.add(node.name)
        elif isinstance(node, (ast.Import, ast.ImportFrom)):
            bound.update((a.asname or a.name).split(".")[0] for a in node.names)
        elif isinstance(node, ast.arg):
            bound.add(node.arg)
        elif isinstance(node, ast.ExceptHandler) and node.name:
            bound.add(node.name)
    seen: list[str] = []
    for node in ast.walk(tree):
        if (isinstance(node, ast.Name) and isinstance(node.ctx, ast.Load)
                and node.id not in bound and not hasattr(builtins, node.id)
                and node.id not in seen):
            seen.append(node.id)
    return seen
