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

    A module already imported is returned as it is. Not thread-safe on that first use
    (nor is Python 3.11's :class:`importlib.util.LazyLoader`): labkit's threads (the rig's
    reader, the grader's pool) use neither module.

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
    module = importlib.util.module_from_spec(spec)
    module.__class__ = _DeferredModule
    sys.modules[name] = module
    return module


class _DeferredModule(ModuleType):
    """A module whose code runs at the first use of one of its attributes.

    Written here, not :class:`importlib.util.LazyLoader`, for what happens when that first
    use is interrupted (Ctrl-C during the 2 s import of python-control, a grading cell
    stopped at its CPU share): the standard loader leaves a half-run module in
    ``sys.modules``, and every later use fails with a puzzling "cannot import name"; this
    one puts the module back as it was, and the next use imports it again.
    """

    def __getattribute__(self, attr: str):
        namespace = ModuleType.__getattribute__(self, "__dict__")
        before = dict(namespace)
        self.__class__ = ModuleType      # from here on, attributes are the module's own
        try:
            namespace["__spec__"].loader.exec_module(self)
        except BaseException:
            namespace.clear()
            namespace.update(before)
            self.__class__ = _DeferredModule
            raise
        return getattr(self, attr)
