"""labkit._base.lazy: third-party modules imported at their first use, and a first use that is
interrupted (Ctrl-C in the 2 s import of python-control, a grading cell stopped at its CPU
share) leaves the module to be imported again, not half-run."""

from __future__ import annotations

import sys
from types import ModuleType

import pytest

from labkit._base.lazy import lazy_module

MODULE = """\
import os
before_the_stop = True
if os.environ.pop("LAZY_TEST_INTERRUPT", None):
    raise KeyboardInterrupt
answer = 42
"""


@pytest.fixture
def deferred(tmp_path, monkeypatch):
    (tmp_path / "labkit_lazy_probe.py").write_text(MODULE)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(sys.modules, "labkit_lazy_probe", raising=False)
    yield lambda: lazy_module("labkit_lazy_probe")
    sys.modules.pop("labkit_lazy_probe", None)


def _own_names(module) -> set[str]:
    return set(ModuleType.__getattribute__(module, "__dict__"))


def test_the_module_runs_at_its_first_use_only(deferred):
    module = deferred()
    assert "answer" not in _own_names(module)
    assert module.answer == 42 and "answer" in _own_names(module)
    assert lazy_module("labkit_lazy_probe") is module is sys.modules["labkit_lazy_probe"]


def test_an_interrupted_first_use_imports_it_again_at_the_next(deferred, monkeypatch):
    monkeypatch.setenv("LAZY_TEST_INTERRUPT", "1")
    module = deferred()
    with pytest.raises(KeyboardInterrupt):
        _ = module.answer
    assert "before_the_stop" not in _own_names(module)   # nothing of the half-run kept
    from labkit_lazy_probe import answer  # where students met "cannot import name"
    assert answer == 42 and module.answer == 42
    assert sys.modules["labkit_lazy_probe"] is module


def test_a_module_that_does_not_exist_is_named():
    with pytest.raises(ModuleNotFoundError, match="no_such_module_here"):
        lazy_module("no_such_module_here")
