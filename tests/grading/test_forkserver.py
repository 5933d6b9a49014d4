"""labkit.grading._forkserver's parts that run outside the sandbox: which paths a job could
change, how the writable places are put back, and how the server tells that a job changed it.

The server as a whole runs only under bubblewrap; the hostile submissions against it are in
tests/system/test_grading_hostile.py.
"""

from __future__ import annotations

import base64
import os
import stat
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.skipif(sys.platform != "linux", reason="the fork server runs under "
                                "bubblewrap (Linux) only")

from labkit.grading import _forkserver as fs  # noqa: E402  (Linux only: ctypes.CDLL(None))


def _places(tmp_path: Path) -> fs.Places:
    """Places that hold only a folder of this test's: the real ones would empty /tmp."""
    base = tmp_path / "bound"
    base.mkdir()
    places = fs.Places(base, home=base / "home")
    places.roots = [base]
    places.modes = {base: stat.S_IMODE(os.lstat(base).st_mode)}
    return places


def test_a_folder_this_user_owns_is_not_a_safe_import_path(tmp_path):
    assert not fs.safe_path(str(tmp_path))
    assert not fs.safe_path(str(tmp_path / "not" / "made" / "yet"))   # its parent decides
    link = tmp_path / "link"
    link.symlink_to("/")
    assert not fs.safe_path(str(link))        # the link itself can be replaced
    assert not fs.safe_path("")               # the working folder (here: pytest's, writable)


def test_a_path_on_a_read_only_mount_is_safe(tmp_path, monkeypatch):
    real_statvfs = os.statvfs

    class ReadOnly:
        def __init__(self, path):
            here = Path(path)
            under = here == tmp_path or tmp_path in here.parents or here in tmp_path.parents
            self.f_flag = real_statvfs(path).f_flag | (os.ST_RDONLY if under else 0)

    monkeypatch.setattr(fs.os, "statvfs", ReadOnly)
    monkeypatch.setattr(fs.os.path, "ismount", lambda p: Path(p) == tmp_path)
    inside = tmp_path / "lib"
    inside.mkdir()
    assert fs.safe_path(str(inside))          # up to a read-only mount point: safe
    monkeypatch.setattr(fs.os.path, "ismount", lambda p: False)
    assert fs.safe_path(str(inside))          # read-only all the way up to /
    monkeypatch.setattr(fs.os, "statvfs", real_statvfs)
    assert not fs.safe_path(str(inside))      # the same folder, writable


def test_reset_puts_back_what_a_job_did_to_its_places(tmp_path):
    places = _places(tmp_path)
    assert places.reset() == []
    assert places.home.is_dir() and stat.S_IMODE(places.home.stat().st_mode) == 0o700
    job = places.fresh_folder()
    assert job == places.base / "job-1" and not any(job.iterdir())
    # what a hostile job leaves: a planted module in a read-only subfolder, an unreadable
    # folder, the place itself made unusable
    planted = job / "ro"
    planted.mkdir()
    (planted / "bdb.py").write_text("raise SystemExit")
    planted.chmod(0o500)
    (job / "locked").mkdir(mode=0)
    places.base.chmod(0)
    assert places.reset() == []
    assert stat.S_IMODE(os.lstat(places.base).st_mode) == places.modes[places.base]
    assert sorted(p.name for p in places.base.iterdir()) == ["home"]
    assert places.fresh_folder().name == "job-2"        # never the same folder twice


def test_reset_says_what_it_could_not_do(tmp_path):
    places = _places(tmp_path)
    places.roots.append(tmp_path / "gone")
    places.modes[tmp_path / "gone"] = 0o700
    problems = places.reset()
    assert problems and all("gone" in p for p in problems)
    assert "could not be restored" in problems[0]


def test_state_is_equal_until_something_a_job_could_change_does(tmp_path, monkeypatch):
    places = _places(tmp_path)
    places.reset()
    before = fs.state(places)
    assert fs.state(places) == before and fs.changes(before, fs.state(places)) == []
    (places.base / "left-behind").write_text("x")
    monkeypatch.setenv("LABKIT_PLANTED", "1")
    monkeypatch.setitem(sys.modules, "bdb_planted_by_a_job", object())
    monkeypatch.syspath_prepend(str(tmp_path))
    found = fs.changes(before, fs.state(places))
    assert any(c.startswith("sys.modules: bdb_planted_by_a_job added") for c in found)
    assert any(c.startswith("environment: ") and "LABKIT_PLANTED" in c for c in found)
    assert any(c.startswith("folders: ") and str(places.base) in c for c in found)
    assert any(c.startswith("sys.path: ") for c in found)
    assert any(c.startswith("unsafe sys.path: ") for c in found)


def test_changes_says_which_modules_went():
    before = {"sys.modules": ["a", "b", "c"]}
    assert fs.changes(before, {"sys.modules": ["a"]}) == ["sys.modules: b, c removed"]
    assert fs.changes({"working folder": "/"}, {"working folder": "/tmp"}) == \
        ["working folder: / became /tmp"]


def test_outcome_of_reads_the_answer_line():
    answer = {"returncode": 0, "stdout": base64.b64encode(b'{"done": true}\n').decode(),
              "stderr": "", "stopped": None, "cpu_seconds": 0.25}
    done = fs.outcome_of(answer)
    assert done.returncode == 0 and done.stdout == b'{"done": true}\n'
    assert done.cpu_seconds == 0.25 and done.stopped is None
