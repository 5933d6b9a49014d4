"""labkit._base.computed_once: the long searches the report and notebooks 06–07 share in one
test run."""

from __future__ import annotations

import os
import pickle
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from labkit._base import computed_once as _computed_once
from labkit._base.computed_once import FOLDER_VARIABLE
from labkit.course import setups

# A module the test and its subprocesses import alike: it counts its runs in a file.
_SEARCH = textwrap.dedent('''
    import os, time
    import numpy as np
    from labkit._base.computed_once import computed_once

    @computed_once(shown_only=("progress",))
    def search(betas=np.array([0.1, 0.5]), seed=5, *, progress=False, pause=0.0):
        with open(os.environ["RUNS"], "a") as f:
            f.write(f"{os.getpid()}\\n")
        time.sleep(pause)
        if seed < 0:
            raise KeyboardInterrupt
        if seed == 99:
            return {"sum": float(np.sum(betas)) + seed, "not picklable": lambda: None}
        return {"sum": float(np.sum(betas)) + seed, "pid": os.getpid()}
''')


@pytest.fixture
def search(tmp_path, monkeypatch):
    (tmp_path / "toy_search.py").write_text(_SEARCH)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setenv("RUNS", str(tmp_path / "runs"))
    shared = tmp_path / "shared"
    shared.mkdir()
    monkeypatch.setenv(FOLDER_VARIABLE, str(shared))
    sys.modules.pop("toy_search", None)
    import toy_search
    yield toy_search.search
    sys.modules.pop("toy_search", None)


def _runs(tmp_path) -> int:
    runs = tmp_path / "runs"
    return len(runs.read_text().split()) if runs.exists() else 0


def test_without_the_folder_every_call_computes(search, tmp_path, monkeypatch):
    monkeypatch.delenv(FOLDER_VARIABLE)
    assert search() == search()
    assert _runs(tmp_path) == 2
    assert not any((tmp_path / "shared").iterdir())     # nothing stored


def test_one_call_however_its_arguments_are_written(search, tmp_path):
    first = search()
    assert search(np.array([0.1, 0.5])) == first        # the default, written out
    assert search(seed=5, progress=True) == first       # progress changes only what is shown
    assert _runs(tmp_path) == 1
    assert search(seed=6)["sum"] == first["sum"] + 1     # other arguments: another result
    assert search(np.array([0.1, 0.6]))["sum"] == pytest.approx(first["sum"] + 0.1)
    assert _runs(tmp_path) == 3


def test_processes_started_together_compute_once(search, tmp_path):
    """The one that asks while another computes waits for its result."""
    script = "import toy_search, json; print(json.dumps(toy_search.search(pause=1.0)))"
    procs = [subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE,
                              text=True, cwd=tmp_path) for _ in range(3)]
    outs = [p.communicate(timeout=60)[0] for p in procs]
    assert all(p.returncode == 0 for p in procs)
    assert len(set(outs)) == 1 and _runs(tmp_path) == 1
    assert search(pause=1.0) == pickle.loads(next((tmp_path / "shared").glob("*.pickle"))
                                             .read_bytes())
    assert _runs(tmp_path) == 1                         # this process read it too


def test_an_interrupted_search_leaves_nothing_and_runs_again(search, tmp_path):
    with pytest.raises(KeyboardInterrupt):
        search(seed=-1)
    assert not list((tmp_path / "shared").glob("*.pickle*"))
    with pytest.raises(KeyboardInterrupt):               # not a stored failure: run again
        search(seed=-1)
    assert _runs(tmp_path) == 2


def test_a_damaged_file_is_computed_again(search, tmp_path):
    first = search()
    (stored,) = (tmp_path / "shared").glob("*.pickle")
    stored.write_bytes(b"\x80\x05not a pickle")
    assert search() == first and _runs(tmp_path) == 2
    assert pickle.loads(stored.read_bytes()) == first   # and stored whole again


def test_a_full_disk_or_a_missing_folder_costs_the_sharing_not_the_result(search, tmp_path,
                                                                         monkeypatch):
    def full(*args, **kwargs):
        raise OSError(28, "No space left on device")

    with monkeypatch.context() as disk:
        disk.setattr(_computed_once.pickle, "dump", full)
        assert search()["sum"] == pytest.approx(5.6)
    assert list((tmp_path / "shared").glob("*.pickle*")) == []   # no half-written file
    monkeypatch.setenv(FOLDER_VARIABLE, str(tmp_path / "no such folder"))
    assert search()["sum"] == pytest.approx(5.6)
    assert _runs(tmp_path) == 2


def test_what_pickle_cannot_write_is_computed_and_returned_not_shared(search, tmp_path):
    assert search(seed=99)["sum"] == pytest.approx(99.6)         # a result with a lambda
    assert search(np.array([0.1]), seed=5, pause=0.0)["sum"] == pytest.approx(5.1)
    assert not list((tmp_path / "shared").glob("search-*.pickle.*.part"))
    assert len(list((tmp_path / "shared").glob("search-*.pickle"))) == 1   # the second only
    with pytest.raises(TypeError):     # an argument pickle cannot key: run as it is (and
        search(betas=lambda: None)     # the toy's own np.sum refuses it)
    assert _runs(tmp_path) == 3


def test_an_edit_of_labkit_is_never_read_as_the_old_result(search, tmp_path, monkeypatch):
    search()
    monkeypatch.setattr(_computed_once, "_source_digest", lambda: "after an edit")
    search()
    assert _runs(tmp_path) == 2
    assert len(list((tmp_path / "shared").glob("*.pickle"))) == 2


def test_the_digest_covers_every_source_file_of_labkit():
    root = Path(_computed_once.__file__).parents[1]   # labkit/
    assert len(_computed_once._source_digest()) == 64
    assert sum(1 for _ in root.rglob("*.py")) > 50       # the subpackages' files too


def test_notebook_06_and_the_report_ask_for_the_same_beta_sweep():
    """Notebook 06 passes its own β array, the report the default: one key (the same bytes)."""
    source = Path(__file__).resolve().parents[2] / "notebooks" / "06_harmony_search.py"
    (line,) = [s for s in source.read_text().splitlines() if s.startswith("betas = ")]
    ours = eval(line.split("=", 1)[1], {"np": np})             # notebook 06's own expression
    assert pickle.dumps(ours, protocol=4) == pickle.dumps(setups.BETAS, protocol=4)


def test_the_test_session_shares_through_a_private_folder():
    folder = Path(os.environ[FOLDER_VARIABLE])
    assert folder.is_dir() and folder.stat().st_mode & 0o077 == 0    # mkdtemp: only us
