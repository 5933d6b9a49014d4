"""``labkit collect``: the class's notebooks, from wherever the hub keeps them, into the
``<folder>/<student>/<exercise>.ipynb`` layout ``labkit grade`` names its rows by.

On a single server (deploy/jupyterhub) each student's work is in their home, e.g.
``/home/jupyter-{student}/labkit/exercises/03_ziegler_nichols.ipynb``; on Kubernetes in a
folder of a shared volume per student. The pattern names where, with ``{student}`` where the
student's name is::

    labkit collect "/home/jupyter-{student}/labkit/exercises/*.ipynb" --out submissions
    labkit grade submissions/*/*.ipynb --solutions solutions --jobs 2

A submission is copied only if it is a regular file no larger than ``max_bytes`` reached
without a symbolic link below the folder the student's name is in: a notebook, or a whole
``exercises`` folder, that links to the solutions, to another student's work or to a device,
or a 10 GB "notebook", is refused with its reason, and the rest of the class is collected.
The path is walked one component at a time through descriptors opened without following
links, so a link swapped in while the class is collected is refused too.

Nothing is written outside ``out``. A student's name is one path component, NFC-normalised
(:func:`student_name`): a folder named ``jupyter-..``, or a name holding a separator or a
control character (a newline), is refused by name; every target folder is resolved and
checked to be ``out/<name>`` (a link planted there is refused). Two folders whose names differ
only in their Unicode form (``zoë`` typed as one character or as ``e`` and a combining
diaeresis) are one student; two files of theirs with one name are a conflict, named in the
refusal.
"""

from __future__ import annotations

import glob
import os
import re
import stat
import unicodedata
from dataclasses import dataclass, field
from pathlib import Path

__all__ = ["Collected", "collect", "student_name"]

MAX_BYTES = 20 * 2**20
"""Largest notebook collected (bytes): the exercises with their figures are under 2 MB."""


@dataclass
class Collected:
    """What :func:`collect` copied and what it refused.

    Attributes
    ----------
    files : list of Path
        The destination paths of the notebooks copied.
    refused : list of (str, str)
        ``(source, reason)`` of each file not copied.
    """

    files: list[Path] = field(default_factory=list)
    refused: list[tuple[str, str]] = field(default_factory=list)

    @property
    def students(self) -> list[str]:
        """The students with at least one notebook collected, sorted."""
        return sorted({p.parent.name for p in self.files})


def student_name(raw: str) -> str:
    """A student's name as the one path component of their folder in ``out``.

    Parameters
    ----------
    raw : str
        The name as the pattern's ``{student}`` matched it.

    Returns
    -------
    str
        ``raw`` in Unicode's NFC form (``unicodedata.normalize("NFC", raw)``): names that
        differ only in how an accent is encoded are one student.

    Raises
    ------
    ValueError
        For an empty name, ``.`` or ``..``, or one holding ``/``, ``\\`` or a control
        character (a newline, a tab, NUL …), naming it.
    """
    name = unicodedata.normalize("NFC", str(raw))
    if name in ("", ".", ".."):
        raise ValueError(f"{raw!r} is not a name: a student's folder would be "
                         f"{'out itself' if name != '..' else 'outside out'}")
    bad = next((c for c in name if c in "/\\" or unicodedata.category(c) == "Cc"), None)
    if bad is not None:
        raise ValueError(f"the name {raw!r} holds {bad!r} (a path separator or a control "
                         "character): not one folder name")
    return name


def collect(pattern: str, out, *, max_bytes: int = MAX_BYTES) -> Collected:
    """Copy every notebook ``pattern`` matches into ``out/<student>/<file name>``.

    Parameters
    ----------
    pattern : str
        A glob (``*``, ``?``, ``[...]``) with exactly one ``{student}``, which matches one
        path component: the student's name (``/home/jupyter-{student}/labkit/exercises/*``).
    out : path
        Folder to copy into (made if missing). A student's earlier copy of the same file is
        replaced: collecting again after a late submission takes the new one.
    max_bytes : int
        Largest file copied.

    Returns
    -------
    Collected
        The copies made and the files refused with their reason (a name that is not one
        folder name, a file whose target is not in ``out``, a second file of one name).

    Raises
    ------
    ValueError
        If ``pattern`` has no ``{student}``, or more than one.
    OSError
        If a copy cannot be written (a full disk): the copies made before it are kept, and no
        half-written one is left.
    """
    if pattern.count("{student}") != 1:
        raise ValueError(f"the pattern {pattern!r} must hold {{student}} exactly once, where "
                         "the student's name is (e.g. /home/jupyter-{student}/labkit/exercises/"
                         "*.ipynb)")
    before, after = pattern.split("{student}")
    name_of = re.compile(_glob_regex(before) + "([^/]+)" + _glob_regex(after) + r"\Z")
    depth = before.count("/")      # the student's path component: theirs from here on
    out = Path(out)
    result = Collected()
    taken: dict[Path, str] = {}
    for source in sorted(glob.glob(before + "*" + after)):
        match = name_of.match(source)
        if match is None:
            continue
        try:
            name = student_name(match.group(1))
            file_name = student_name(Path(source).name)
        except ValueError as exc:
            result.refused.append((source, str(exc)))
            continue
        destination = out / name / file_name
        if destination in taken:   # e.g. ".../{student}/*/x.ipynb": two files, one name
            first = taken[destination]
            alike = "" if name_of.match(first).group(1) == match.group(1) else (
                f" (their folders' names, {name_of.match(first).group(1)!r} and "
                f"{match.group(1)!r}, differ only in Unicode form: one student)")
            result.refused.append((source, f"another file of this student, {first}, "
                                           f"has the same name{alike}"))
            continue
        reason = _copy(source, depth, destination, max_bytes)
        if reason is None:
            taken[destination] = source
            result.files.append(destination)
        else:
            result.refused.append((source, reason))
    return result


def _copy(source: str, depth: int, destination: Path, max_bytes: int) -> str | None:
    """Copy one regular file, following no link from path component ``depth`` on; the reason
    it was refused, or None."""
    parts = source.split("/")
    base = "/".join(parts[:depth]) or ("/" if source.startswith("/") else ".")
    fds = []
    try:
        fds.append(os.open(base, os.O_RDONLY | os.O_DIRECTORY))
        for i, part in enumerate(parts[depth:], depth):
            last = i == len(parts) - 1
            flags = os.O_RDONLY | os.O_NOFOLLOW | (os.O_NONBLOCK if last else os.O_DIRECTORY)
            try:
                fds.append(os.open(part, flags, dir_fd=fds[-1]))
            except OSError as exc:
                here = "/".join(parts[:i + 1])
                if os.path.islink(here):
                    return (f"{here} is a symbolic link (to {os.readlink(here)!r}), not the "
                            "student's own file")
                return f"{here} cannot be read: {exc.strerror}"
        info = os.fstat(fds[-1])
        if not stat.S_ISREG(info.st_mode):
            return "not a regular file"
        if info.st_size > max_bytes:
            return f"{info.st_size / 2**20:.0f} MB: larger than {max_bytes / 2**20:.0f} MB"
        with os.fdopen(fds.pop(), "rb") as f:
            data = f.read(max_bytes + 1)
    finally:
        for fd in fds:
            os.close(fd)
    if len(data) > max_bytes:
        return f"grew past {max_bytes / 2**20:.0f} MB while it was read"
    destination.parent.parent.mkdir(parents=True, exist_ok=True)
    home = destination.parent.parent.resolve() / destination.parent.name
    if destination.parent.is_symlink() or (destination.parent.exists()
                                           and destination.parent.resolve() != home):
        return (f"its folder {destination.parent} is a link (to "
                f"{os.path.realpath(destination.parent)}): nothing is written outside "
                f"{destination.parent.parent}")
    destination.parent.mkdir(exist_ok=True)
    partial = destination.with_name(destination.name + ".part")
    try:
        partial.write_bytes(data)
        partial.replace(destination)  # a grader reading the folder never sees half a notebook
    except BaseException:             # a full disk, Ctrl-C: no half-written copy is left
        partial.unlink(missing_ok=True)
        raise
    return None


def _glob_regex(part: str) -> str:
    """A glob's regular expression (one path component for ``*`` and ``?``)."""
    out, i = [], 0
    while i < len(part):
        ch = part[i]
        if ch == "*":
            out.append("[^/]*")
        elif ch == "?":
            out.append("[^/]")
        elif ch == "[":
            end = part.find("]", i + 1)
            if end == -1:
                out.append(re.escape(ch))
            else:
                body = part[i + 1:end]
                out.append("[" + ("^" + body[1:] if body.startswith("!") else body) + "]")
                i = end
        else:
            out.append(re.escape(ch))
        i += 1
    return "".join(out)
