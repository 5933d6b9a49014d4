"""Long reproductions computed once per test run and shared between its processes.

``make test`` builds the report while nbval runs notebooks 06 and 07 beside it, and both call
the same harmony searches with the same arguments (:func:`labkit.course.setups.beta_sweep`,
:func:`~labkit.course.papers.npid_leadscrew.tuned_cascades`,
:func:`~labkit.course.setups.hs_and_ga`): about 14 s of CPU done twice. With the environment
variable ``LABKIT_SHARED_RESULTS`` naming a folder, the first
process to call one of them with given arguments computes it and stores the result there
(a pickle, written whole); the others read it, and one that asks while another computes waits
for it (a file lock). Without the variable — lectures, students, ``make report`` — nothing is
stored or read, and the call costs nothing more.

The key is the function, its arguments bound to its signature with the defaults filled in (so
``beta_sweep()`` and ``beta_sweep(BETAS)`` are one call), without those that only change what is
shown (a progress bar), and a hash of labkit's own source: a folder kept across an edit is
never read as current. The test session (``conftest.py``) makes a fresh private folder for
each run, so every result is still computed once per run and checked by both of its users
(nbval compares the notebooks' outputs with those stored from a separate build).

Only name a folder no one else can write: reading a pickle runs the code in it.
"""

from __future__ import annotations

import functools
import hashlib
import inspect
import os
import pickle
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

from .filelock import lock_exclusive

__all__ = ["computed_once", "FOLDER_VARIABLE"]

FOLDER_VARIABLE = "LABKIT_SHARED_RESULTS"

F = TypeVar("F", bound=Callable)


def computed_once(*, shown_only: tuple[str, ...] = ()) -> Callable[[F], F]:
    """Decorator: ``fn``'s results shared through ``$LABKIT_SHARED_RESULTS`` (module notes).

    Parameters
    ----------
    shown_only : tuple of str
        Names of arguments that change only what is displayed (e.g. ``"progress"``): left
        out of the key.

    Returns
    -------
    callable
        The decorator; the function it returns takes and gives what ``fn`` does.
    """
    def decorate(fn: F) -> F:
        signature = inspect.signature(fn)

        @functools.wraps(fn)
        def call(*args, **kwargs):
            folder = os.environ.get(FOLDER_VARIABLE)
            if not folder:
                return fn(*args, **kwargs)
            bound = signature.bind(*args, **kwargs)
            bound.apply_defaults()
            arguments = {k: v for k, v in bound.arguments.items() if k not in shown_only}
            try:
                key = hashlib.sha256(pickle.dumps(
                    (fn.__module__, fn.__qualname__, _source_digest(), arguments), protocol=4))
                path = Path(folder) / f"{fn.__name__}-{key.hexdigest()[:24]}.pickle"
                lock = open(path.with_suffix(".lock"), "a")
            except Exception:   # an argument pickle cannot key, no such folder: no sharing
                return fn(*args, **kwargs)
            with lock:
                lock_exclusive(lock)                   # released on close, or if we die
                try:
                    with open(path, "rb") as f:
                        return pickle.load(f)
                except Exception:                      # not there yet, or unreadable: compute
                    pass
                result = fn(*args, **kwargs)
                _store(result, path)
                return result

        return call  # type: ignore[return-value]

    return decorate


def _store(result, path: Path) -> None:
    """Write ``result`` whole or not at all: a full disk, or a result pickle cannot write,
    costs the sharing, not the result."""
    part = path.with_name(f"{path.name}.{os.getpid()}.part")
    try:
        with open(part, "wb") as f:
            pickle.dump(result, f, protocol=pickle.HIGHEST_PROTOCOL)
        os.replace(part, path)
    except Exception:  # noqa: BLE001 — OSError, PicklingError, TypeError: all the same here
        part.unlink(missing_ok=True)


@functools.cache
def _source_digest() -> str:
    """SHA-256 of every ``.py`` file of the labkit package, in path order."""
    root = Path(__file__).resolve().parents[1]   # labkit/
    digest = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        digest.update(str(path.relative_to(root)).encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()
