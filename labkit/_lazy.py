"""Third-party modules imported on first use: python-control and scipy.signal take about 2 s
to import (more on a busy laptop), and the rig's host, its board and the ``labkit`` command
use neither. Module-level names stay as they were (``ct.tf``, ``signal.lfilter``); the
package's own short names are loaded by :mod:`labkit`'s ``__getattr__``."""

from __future__ import annotations

import importlib.util
import sys
from types import ModuleType

__all__ = ["lazy_module"]


def lazy_module(name: str) -> ModuleType:
    """Module ``name``, imported when one of its attributes is first used.

    The standard library's :class:`importlib.util.LazyLoader`; a module already imported is
    returned as it is. Python 3.11's loader is not thread-safe on that first use: labkit's
    threads (the rig's reader, the grader's pool) use neither module.

    Parameters
    ----------
    name : str
        Dotted module name, e.g. ``"control"`` or ``"scipy.signal"``.

    Returns
    -------
    types.ModuleType
    """
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.find_spec(name)
    if spec is None or spec.loader is None:
        raise ModuleNotFoundError(f"no module named {name!r}", name=name)
    spec.loader = importlib.util.LazyLoader(spec.loader)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module
