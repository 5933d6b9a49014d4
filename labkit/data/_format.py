"""Recorded input/output datasets: one documented on-disk format, reading, writing, checking.

Recordings are loaded by name with :func:`labkit.data.load`.

The file format (``.csv``)
--------------------------
A recording is one UTF-8 text file: a header of ``# key: value`` lines whose
values are JSON, then a CSV table with a header row::

    # labkit-dataset: 1
    # name: "pmdc_step"
    # description: "speed step response of the lab PMDC motor"
    # sample_time: 0.001
    # units: {"t": "s", "u": "V", "y": "rad/s", "r": "rad/s"}
    # source: "labkit virtual rig (simulated)"
    # how: "python data/generate.py pmdc_step (seed 1)"
    # rig: {"tachometer": "1.9 V per 1000 rpm", "adc_bits": 10}
    t,u,y,r
    0,0,0,0
    0.001,6,0,300
    ...

* Columns: ``t`` (time, s), ``u`` (input), ``y`` (measured output) are
  required; ``r`` (reference) is optional; any further column is kept as an
  extra channel (``Dataset.extra``). Every column needs a unit in ``units``.
* One sample a line, a value for every column; no blank lines inside the table
  (blank lines at the very end are ignored).
* Samples are uniform: the time step must equal ``sample_time`` (within
  0.1 %) on every line. Nothing is resampled, interpolated or dropped: a file
  that breaks a rule raises :class:`DatasetError` naming the file, the line
  (1-based, as an editor shows it) or column, and what is wrong.
* A sample that was never received (a frame lost on the rig link) is written
  ``nan`` in the signal columns; ``t`` is always a number, so the time step
  stays uniform. :attr:`Dataset.missing` marks those rows; identification
  refuses them with a message, and :meth:`Dataset.fill_missing` fills them
  (interpolated or held), saying so in ``how``. Recordings from the rig also
  list them in the header (``lost_frames``, ``lost_rows``). Infinite values
  and empty fields are errors.
* ``labkit-dataset`` is the format version; ``name``, ``description``,
  ``source`` (where the data came from), ``how`` (how it was made, enough to
  make it again) and ``rig`` (rig settings) are free text or JSON objects;
  other keys are kept in ``Dataset.meta``.

A :class:`DatasetWriter` writes the same format one sample at a time, each
line on disk as it comes and only whole lines (a write the disk cuts short is
undone), so a recording cut short by a crash, an unplugged rig or a full disk is
still a readable file holding every row received before it. Metadata values
are one line of JSON each (line breaks U+0085/U+2028/U+2029 escaped, NaN and
infinities refused); a UTF-8 byte-order mark is accepted.
"""

from __future__ import annotations

import io
import json
import math
import numbers
import os
import re
import stat
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import pandas as pd

from .._base import validate as check
from ..errors import DatasetError

__all__ = ["Dataset", "DatasetWriter", "read", "read_header", "DATA_DIR", "FORMAT_VERSION",
           "UNITS"]

FORMAT_VERSION = 1
DATA_DIR = Path(os.environ.get("LABKIT_DATA", Path(__file__).resolve().parents[2] / "data"))
"""Folder of the datasets shipped with labkit (override with ``$LABKIT_DATA``)."""

UNITS = {
    "time": ("s",),
    "signal": ("V", "A", "N", "N·m", "%", "rad/s", "rpm", "rad", "deg", "m", "mm", "in",
               "m/s", "mm/s", "in/s", "counts", "1"),
}
"""Units a dataset may declare: time must be in seconds; signals in one of these."""

_REQUIRED = ("t", "u", "y")
_TIME_RTOL = 1e-3


@dataclass
class Dataset:
    """A uniformly sampled input/output recording.

    Parameters
    ----------
    t : array_like, shape (n,)
        Sample times (s), strictly increasing and uniform.
    u : array_like, shape (n,)
        Input (e.g. drive voltage in V), applied from ``t[k]`` to ``t[k+1]``.
    y : array_like, shape (n,)
        Measured output (e.g. speed in rad/s) at ``t[k]``.
    r : array_like, shape (n,), optional
        Reference, for closed-loop recordings.
    units : dict
        Unit of each column, e.g. ``{"t": "s", "u": "V", "y": "rad/s"}``.
    name, description, source, how : str
        Identification and provenance (see the module docstring).
    rig : dict
        Rig settings at recording time.
    extra : dict of str → array
        Further recorded channels (current, encoder counts, …), same length.
    meta : dict
        Any other metadata.
    """

    t: np.ndarray
    u: np.ndarray
    y: np.ndarray
    r: np.ndarray | None = None
    units: dict = field(default_factory=lambda: {"t": "s", "u": "V", "y": "rad/s"})
    name: str = ""
    description: str = ""
    source: str = ""
    how: str = ""
    rig: dict = field(default_factory=dict)
    extra: dict = field(default_factory=dict)
    meta: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        columns = {"t": self.t, "u": self.u, "y": self.y}
        if self.r is not None:
            columns["r"] = self.r
        columns.update(self.extra)
        arrays = _check_columns(columns, self.units, path=None, first_line=None)
        self.t, self.u, self.y = arrays["t"], arrays["u"], arrays["y"]
        self.r = arrays.get("r")
        self.extra = {k: arrays[k] for k in self.extra}

    @classmethod
    def _of_checked(cls, **fields) -> Dataset:
        """A Dataset of columns :func:`_check_columns` has passed already (:func:`read`
        checks them naming the file's lines), without checking them twice (0.1 s for a
        200 MB recording). Every field is given."""
        data = cls.__new__(cls)
        data.__dict__.update(fields)
        return data

    # -------------------------------------------------------------- properties
    @property
    def sample_time(self) -> float:
        """Time step (s)."""
        return float((self.t[-1] - self.t[0]) / (self.t.size - 1))

    @property
    def missing(self) -> np.ndarray:
        """Rows with a missing sample (NaN in any signal column), as a boolean mask."""
        signals = [v for k, v in self.columns().items() if k != "t"]
        return np.any(np.isnan(np.vstack(signals)), axis=0)

    def fill_missing(self, method: str = "linear") -> Dataset:
        """A copy with every missing sample filled, noted in ``how``.

        Parameters
        ----------
        method : {"linear", "hold"}
            ``"linear"`` interpolates each column in time between its neighbours
            (the ends take the nearest sample); ``"hold"`` repeats the sample before
            (the first valid one at the start), as a zero-order hold would.

        Returns
        -------
        Dataset
            A copy with the NaNs of ``u``, ``y``, ``r`` and the extra channels filled and a
            note added to ``how``; this dataset itself when nothing is missing.

        Raises
        ------
        ValueError
            For an unknown method, or a column with no sample at all.
        """
        if method not in ("linear", "hold"):
            raise ValueError(f"fill_missing: method must be 'linear' or 'hold', got {method!r}")
        mask = self.missing
        if not mask.any():
            return self
        filled = {}
        for name, values in self.columns().items():
            gap = np.isnan(values)
            if name == "t" or not gap.any():
                filled[name] = values
                continue
            if gap.all():
                raise ValueError(f"fill_missing: column '{name}' of {self.name or 'the dataset'}"
                                 " has no sample to fill from")
            known = np.flatnonzero(~gap)
            if method == "linear":
                filled[name] = np.interp(self.t, self.t[known], values[known])
            else:  # index of the last known sample at or before each row
                last = np.maximum.accumulate(np.where(gap, -1, np.arange(values.size)))
                filled[name] = values[np.where(last < 0, known[0], last)]
        note = f"{int(mask.sum())} missing samples filled ({method})"
        return replace(self, u=filled["u"], y=filled["y"], r=filled.get("r"),
                       extra={k: filled[k] for k in self.extra},
                       how=f"{self.how}; {note}" if self.how else note)

    @property
    def duration(self) -> float:
        """Time from the first to the last sample (s)."""
        return float(self.t[-1] - self.t[0])

    def __len__(self) -> int:
        return self.t.size

    def columns(self) -> dict[str, np.ndarray]:
        """Every column by name, in file order.

        Returns
        -------
        dict of str → numpy.ndarray
            ``t``, ``u``, ``y``, then ``r`` if present, then the extra channels (the
            dataset's own arrays, not copies).
        """
        out = {"t": self.t, "u": self.u, "y": self.y}
        if self.r is not None:
            out["r"] = self.r
        out.update(self.extra)
        return out

    def to_frame(self) -> pd.DataFrame:
        """The samples as a DataFrame indexed by time.

        Returns
        -------
        pandas.DataFrame
            One column per signal (:meth:`columns` without ``t``), indexed by ``t`` (s).
        """
        return pd.DataFrame(self.columns()).set_index("t")

    # --------------------------------------------------------------- slicing
    def __getitem__(self, index: slice) -> Dataset:
        """A contiguous part of the recording, e.g. ``data[1000:2000]`` (samples)."""
        if not isinstance(index, slice) or index.step not in (None, 1):
            raise TypeError("a Dataset is sliced by a contiguous range of samples, "
                            "e.g. data[100:500]")
        cols = {k: v[index] for k, v in self.columns().items()}
        if cols["t"].size < 2:
            raise DatasetError(f"the slice {index} leaves fewer than 2 samples")
        return replace(self, t=cols["t"], u=cols["u"], y=cols["y"], r=cols.get("r"),
                       extra={k: cols[k] for k in self.extra})

    def window(self, t_start: float, t_end: float) -> Dataset:
        """The samples with ``t_start <= t < t_end`` (s).

        Parameters
        ----------
        t_start, t_end : float
            First time included and first time left out (s).

        Returns
        -------
        Dataset
            The contiguous part, with the same metadata.

        Raises
        ------
        DatasetError
            If fewer than 2 samples fall in the window.
        """
        t_start = check.finite("t_start", t_start, where="Dataset.window")
        t_end = check.finite("t_end", t_end, where="Dataset.window")
        k0, k1 = np.searchsorted(self.t, [t_start, t_end])
        return self[int(k0):int(k1)]

    def split(self, fraction: float = 0.7) -> tuple[Dataset, Dataset]:
        """Contiguous estimation and validation parts: the first ``fraction`` and the rest.

        Contiguous, not shuffled: a dynamic model is validated on a later stretch
        of the same experiment, as the System Identification Toolbox does.

        Parameters
        ----------
        fraction : float
            Share of the samples in the estimation part, strictly between 0 and 1
            (rounded to a whole number of samples).

        Returns
        -------
        estimation, validation : Dataset
            The first part and the rest; the validation part starts where the other ends.

        Raises
        ------
        ValueError
            If ``fraction`` is not strictly between 0 and 1.
        DatasetError
            If either part would have fewer than 2 samples.
        """
        fraction = check.finite("fraction", fraction, where="Dataset.split")
        if not 0 < fraction < 1:
            raise ValueError(f"fraction must be between 0 and 1, got {fraction}")
        k = int(round(fraction * len(self)))
        return self[:k], self[k:]

    # ------------------------------------------------------------------ disk
    def header(self) -> dict:
        """The metadata written above the table.

        Returns
        -------
        dict
            Format version, name, description, sample time (s), units, source, how and rig,
            then the keys of :attr:`meta` (which win over the others).
        """
        head = {"labkit-dataset": FORMAT_VERSION, "name": self.name,
                "description": self.description, "sample_time": _round_time(self.sample_time),
                "units": self.units, "source": self.source, "how": self.how, "rig": self.rig}
        head.update(self.meta)
        return head

    def save(self, path) -> Path:
        """Write the recording in labkit's format (see the module docstring); returns the path.

        Numbers are written with 10 significant digits, so the same data gives
        the same bytes on every machine.

        Parameters
        ----------
        path : str or path
            File to write; an existing file is replaced, a missing folder is made.

        Returns
        -------
        pathlib.Path
            ``path`` as a :class:`~pathlib.Path`.
        """
        path = Path(path)
        cols = self.columns()
        with DatasetWriter(path, list(cols), self.header()) as writer:
            writer.write_block(np.column_stack(list(cols.values())))
        return path

    def plot(self, axes=None):
        """Input (bottom) and output with reference (top) against time; returns the figure.

        Parameters
        ----------
        axes : (Axes, Axes), optional
            Output and input axes to draw on; a new two-row figure by default.

        Returns
        -------
        matplotlib.figure.Figure
            The figure holding the axes.
        """
        from ..plots import signal_axes

        fig, ax_y, ax_u = signal_axes(axes, figsize=(8, 4.5))
        if self.r is not None:
            ax_y.plot(self.t, self.r, "k--", lw=1.2, label="reference r")
        ax_y.plot(self.t, self.y, lw=1.0, label="measured y")
        ax_u.plot(self.t, self.u, lw=1.0, color="C1")
        ax_y.set_ylabel(f"y ({self.units.get('y', '')})")
        ax_u.set_ylabel(f"u ({self.units.get('u', '')})")
        ax_u.set_xlabel("time t (s)")
        ax_y.set_title(self.name or "dataset")
        ax_y.legend(loc="best")
        return fig

    def __repr__(self) -> str:
        cols = ", ".join(f"{k} ({self.units.get(k, '?')})" for k in self.columns())
        return (f"Dataset({self.name!r}: {len(self)} samples at {self.sample_time:g} s, "
                f"{self.duration:g} s; columns {cols})")


class DatasetWriter:
    """Write a recording sample by sample, each line on disk as it arrives.

    >>> with DatasetWriter("run.csv", ["t", "u", "y"], header) as w:   # doctest: +SKIP
    ...     w.write(0.0, 1.0, 0.0)

    Only whole lines reach the file: each row is one ``os.write`` of its line, and a write
    the disk cuts short (full, quota, file-size limit) is undone by truncating the file
    back to the last whole row before the ``OSError`` is raised. So whatever happens,
    the file loads with :func:`load` and holds the rows written before the failure
    (``rows`` counts them).

    Parameters
    ----------
    path : str or path
        The file to write (replaced if it exists; its folder is made).
    columns : list of str
        Column names, in the order of :meth:`write`'s values; they must include ``t``, ``u``
        and ``y``.
    header : dict
        The recording's metadata, one ``# key: value`` line each (values as JSON).
    """

    def __init__(self, path, columns: list[str], header: dict) -> None:
        if isinstance(columns, str | bytes) or not all(isinstance(c, str) for c in columns):
            raise DatasetError(f"columns must be a list of names, got {columns!r}", path=path)
        if not isinstance(header, dict):
            raise DatasetError(f"header must be a dict, got {type(header).__name__}", path=path)
        missing = [c for c in _REQUIRED if c not in columns]
        if missing:
            raise DatasetError(f"columns must include {', '.join(_REQUIRED)}; "
                               f"missing {', '.join(missing)}", path=path)
        self.path, self.columns = Path(path), list(columns)
        self._t = self.columns.index("t")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.rows = 0
        lines = [f"# {key}: {_header_json(value)}\n" for key, value in header.items()]
        self._fd: int | None = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        self._size = 0
        try:
            self._append("".join(lines) + ",".join(self.columns) + "\n")
        except BaseException:  # not even the header fits (a full disk): leave no open file
            self.close()
            raise

    def _append(self, text: str) -> None:
        """One whole piece of text at the end of the file, or none of it (OSError)."""
        if self._fd is None:
            raise ValueError(f"{self.path} is closed")
        data = text.encode("utf-8")
        done = 0
        try:
            while done < len(data):
                done += os.write(self._fd, data[done:])
        except OSError:
            try:
                os.ftruncate(self._fd, self._size)  # back to the last whole row
            except OSError:
                pass
            raise
        self._size += done

    def write(self, *values: float) -> None:
        """Append one sample (one value per column).

        Parameters
        ----------
        *values : float
            The sample, in the order of ``columns`` (``nan`` for a missing value).

        Raises
        ------
        ValueError
            If the number of values is not the number of columns, a value is not a number
            (a string, a bool) or is infinite, the time is nan, or the file is closed; it
            names the column (nothing written).
        OSError
            If the disk cuts the write short (the partial line is removed first).
        """
        if len(values) != len(self.columns):
            raise ValueError(f"expected {len(self.columns)} values ({', '.join(self.columns)}), "
                             f"got {len(values)}")
        for j, v in enumerate(values):   # one sample at a time (a live recording): no numpy
            if _not_a_number(v):
                self._refuse(0, j, v, "must be a number")
            x = float(v)
            if math.isinf(x) or (math.isnan(x) and j == self._t):
                self._refuse(0, j, x, _MUST_BE_FINITE)
        self._append(",".join(_fmt(v) for v in values) + "\n")
        self.rows += 1

    def write_block(self, rows: np.ndarray) -> None:
        """Append many samples at once (shape (n, columns)).

        Parameters
        ----------
        rows : array_like, shape (n, len(columns))
            One sample per row, in the order of ``columns``.

        Raises
        ------
        ValueError
            If the file is closed, ``rows`` is not (n, len(columns)), or holds a value
            :meth:`write` refuses, named by column and row (nothing written).
        OSError
            If the disk cuts the write short (the partial block is removed first).
        """
        shape = np.shape(rows)
        if len(shape) != 2 or shape[1] != len(self.columns):
            raise ValueError(f"{self.path.name}: write_block takes rows of {len(self.columns)} "
                             f"values ({', '.join(self.columns)}), got an array of shape "
                             f"{shape}")
        rows = self._checked(rows)
        buf = io.StringIO()
        np.savetxt(buf, rows, fmt="%.10g", delimiter=",")
        self._append(buf.getvalue().replace("e+", "e"))
        self.rows += rows.shape[0]

    def _checked(self, rows) -> np.ndarray:
        """``rows`` as floats, or a ValueError naming the first value the file would refuse
        when loaded: not a number (a string, a bool), infinite, or a missing time."""
        # a list is looked at value by value (numpy would make [0.0, True] floats, and
        # [0.0, "2"] strings); an array of numbers has nothing to look at
        table = rows if isinstance(rows, np.ndarray) else np.asarray(rows, dtype=object)
        if table.dtype.kind not in "iuf":   # strings, bools, objects: the first non-number
            for k, v in enumerate(table.flat):
                if _not_a_number(v):
                    self._refuse(*divmod(k, len(self.columns)), v, "must be a number")
        values = table.astype(float)
        bad = np.isinf(values)
        bad[:, self._t] |= np.isnan(values[:, self._t])
        if bad.any():
            i, j = np.argwhere(bad)[0]
            self._refuse(i, j, values[i, j], _MUST_BE_FINITE)
        return values

    def _refuse(self, row: int, column: int, value, what: str) -> None:
        raise ValueError(f"{self.path.name}: {self.columns[column]} (row {row} of this write) "
                         f"{what}, got {value!r}")

    def close(self) -> None:
        """Sync and close the file (safe to call twice; closes even if the sync fails)."""
        fd, self._fd = self._fd, None
        if fd is not None:
            try:
                os.fsync(fd)
            finally:
                os.close(fd)

    def __enter__(self) -> DatasetWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


# ---------------------------------------------------------------------- reading
def read_header(path: Path | str) -> dict:
    """The metadata of one recording, without reading its table (a folder is searched fast).

    Parameters
    ----------
    path : pathlib.Path or str
        The ``.csv`` file.

    Returns
    -------
    dict
        The ``# key: value`` lines as a dictionary (``rig``, ``name``, ``units``, …).

    Raises
    ------
    DatasetError
        If the file cannot be read or is not a labkit dataset (no ``labkit-dataset`` line).
    """
    path = Path(path)
    try:
        with _open_regular(path) as file:
            head, _, _ = _read_head(file, path)
    except OSError as exc:
        raise DatasetError(f"cannot read it: {exc.strerror or exc}", path=path) from None
    if "labkit-dataset" not in head:
        raise DatasetError("no '# labkit-dataset: 1' header line: not a labkit dataset (see "
                           "labkit.data for the format)", path=path, line=1)
    return head


_KINDS = ((stat.S_ISFIFO, "a FIFO (named pipe)"), (stat.S_ISCHR, "a character device"),
          (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket"),
          (stat.S_ISDIR, "a folder"))


def _open_regular(path: Path):
    """``path`` opened for reading in binary, or a DatasetError if it is not a regular file.

    A FIFO or a device named ``*.csv`` (or a link to one, such as ``/dev/zero``) would block
    the open or never end the read: it is refused by what it is, before a byte is read. The
    file is opened first without blocking (``O_NONBLOCK`` where the OS has it) and checked on
    the open descriptor, so a file swapped in between cannot slip through.
    """
    fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_BINARY", 0))
    try:
        mode = os.fstat(fd).st_mode
        if not stat.S_ISREG(mode):
            what = next((name for test, name in _KINDS if test(mode)), "not a regular file")
            raise DatasetError(f"it is {what}, not a recording: only regular files are read",
                               path=path)
        if hasattr(os, "set_blocking"):
            os.set_blocking(fd, True)
        return os.fdopen(fd, "rb")
    except BaseException:
        os.close(fd)
        raise


def read(path: Path | str) -> Dataset:
    """Read and check one recording in labkit's format (see the module docstring).

    :func:`labkit.data.load` is the usual way in: it also takes a name or a string.

    Parameters
    ----------
    path : pathlib.Path or str
        The ``.csv`` file.

    Returns
    -------
    Dataset
        The samples and the metadata; header keys labkit does not know go to ``meta``.

    Raises
    ------
    DatasetError
        If the file breaks the format; the message names the file, the line (1-based)
        or column, and what is wrong.
    """
    path = Path(path)
    head, lines, names, (start, end) = _scan(path)
    header_line = len(lines)
    arrays = _parse_table_fast(path, names, start, end)
    if arrays is None:  # something is wrong: find what and where, line by line
        arrays = _parse_table_text(_read_bytes(path)[start:end], names, path, header_line)
    units = head.get("units")
    arrays = _check_columns(arrays, units, path=path, first_line=header_line + 1)
    declared = head.get("sample_time")
    if declared is not None:
        actual = (arrays["t"][-1] - arrays["t"][0]) / (arrays["t"].size - 1)
        if not isinstance(declared, int | float) or not math.isfinite(declared) or \
                declared <= 0 or abs(actual - declared) > _TIME_RTOL * declared:
            raise DatasetError(f"sample_time in the metadata is {declared!r} s but the time "
                               f"column steps by {actual:.6g} s", path=path,
                               line=_header_line_of(lines, "sample_time"))
    known = {"labkit-dataset", "name", "description", "sample_time", "units", "source", "how",
             "rig"}
    extra_cols = [c for c in names if c not in ("t", "u", "y", "r")]
    return Dataset._of_checked(
        t=arrays["t"], u=arrays["u"], y=arrays["y"], r=arrays.get("r"), units=units,
        name=head.get("name") or path.stem, description=head.get("description", ""),
        source=head.get("source", ""), how=head.get("how", ""), rig=head.get("rig") or {},
        extra={c: arrays[c] for c in extra_cols},
        meta={k: v for k, v in head.items() if k not in known})


def _read_bytes(path: Path) -> bytes:
    """The whole file as bytes; a DatasetError if it cannot be read or is empty."""
    try:
        with _open_regular(path) as file:
            raw_bytes = file.read()
    except OSError as exc:
        raise DatasetError(f"cannot read it: {exc.strerror or exc}", path=path) from None
    if not raw_bytes or raw_bytes.isspace():   # (strip() would copy 200 MB to say so)
        raise DatasetError("the file is empty", path=path)
    return raw_bytes


def _scan(path: Path) -> tuple[dict, list[str], list[str], tuple[int, int]]:
    """The metadata, the header's lines and the column names, checked; and where the table
    lies in the file: (its first byte, the end of its last value).

    Only the header is read here, line by line, and the file's last few kilobytes (for the
    blank lines a recording may end with): the table, which may be hundreds of megabytes,
    is read once, by the CSV parser.
    """
    try:
        with _open_regular(path) as file:
            size = os.fstat(file.fileno()).st_size
            head, lines, offset = _read_head(file, path)
            if not head and all(not line.strip() for line in lines) and \
                    (offset >= size or file.read().isspace()):
                raise DatasetError("the file is empty", path=path)
            end = _end_of_values(file, offset, size)
    except OSError as exc:
        raise DatasetError(f"cannot read it: {exc.strerror or exc}", path=path) from None
    k = len(lines) - 1   # the column row's index
    if "labkit-dataset" not in head:
        raise DatasetError("no '# labkit-dataset: 1' header line: not a labkit dataset (see "
                           "labkit.data for the format)", path=path, line=1)
    if head["labkit-dataset"] != FORMAT_VERSION:
        raise DatasetError(f"format version {head['labkit-dataset']!r} is not supported "
                           f"(this labkit reads version {FORMAT_VERSION})", path=path, line=1)
    if lines[k].startswith("#") or not lines[k].strip():
        raise DatasetError("no column header row after the metadata", path=path,
                           line=k + 1 + lines[k].startswith("#"))
    names = [c.strip() for c in lines[k].split(",")]
    if all(_is_number(c) for c in names):
        raise DatasetError(f"no column header row after the metadata: this line reads as data "
                           f"({lines[k].strip()!r}); the table starts with a row naming the "
                           "columns, e.g. t,u,y", path=path, line=k + 1)
    _check_names(names, path, k + 1)
    if end <= offset:
        raise DatasetError("the table has a header but no samples", path=path, line=k + 1)
    return head, lines, names, (offset, end)


def _read_head(file, path: Path) -> tuple[dict, list[str], int]:
    """The ``# key: value`` lines from the start of an open file, parsed, and the first line
    after them (the column row); returns (metadata, the lines read, the offset after them)."""
    head, lines, offset = {}, [], 0
    while raw := file.readline():
        if not lines and raw.startswith(b"\xef\xbb\xbf"):   # a UTF-8 byte-order mark (Excel,
            raw, offset = raw[3:], 3                           # Notepad)
        offset += len(raw)
        lines.append(_decode_line(raw, 0, len(raw.rstrip(b"\r\n")), path, len(lines) + 1))
        if not lines[-1].startswith("#"):
            break
        head.update(_parse_header_line(lines[-1], path, len(lines)))
    return head, lines, offset


def _end_of_values(file, start: int, size: int) -> int:
    """The offset just past the table's last value: the file's end without the whitespace and
    blank lines after it (read backwards a block at a time, from ``size`` down to ``start``)."""
    end = size
    while end > start:
        block = max(start, end - 4096)
        file.seek(block)
        kept = len(file.read(end - block).rstrip(b" \t\r\n"))
        if kept:
            return block + kept
        end = block
    return start


class _Slice(io.RawIOBase):
    """Bytes ``start:end`` of an open binary file, as a file of their own (what the CSV
    parser reads: the table without the header and without the blank lines after it)."""

    def __init__(self, file, start: int, end: int) -> None:
        file.seek(start)
        self._file, self._left = file, end - start

    def readable(self) -> bool:
        return True

    def readinto(self, buffer) -> int:
        n = self._file.readinto(memoryview(buffer)[:min(len(buffer), self._left)])
        self._left -= n
        return n


def _commas_and_lines(path: Path, start: int, end: int) -> tuple[int, int]:
    """(commas, lines) in bytes ``start:end`` of the file, counted a block at a time."""
    commas, newlines = 0, 0
    with _open_regular(path) as file:
        file.seek(start)
        left = end - start
        while left > 0:
            block = file.read(min(left, 1 << 23))
            if not block:
                break
            commas, newlines = commas + block.count(b","), newlines + block.count(b"\n")
            left -= len(block)
    return commas, newlines + 1


def _decode_line(data: bytes, start: int, end: int, path: Path, number: int) -> str:
    try:
        return data[start:end].decode("utf-8").rstrip("\r")
    except UnicodeDecodeError as exc:
        raise DatasetError(f"not a UTF-8 text file ({exc.reason} at byte {start + exc.start})",
                           path=path, line=number) from None


_NAN_TEXT = ["nan", "NaN", "NAN", "Nan"]


def _parse_table_fast(path: Path, names: list[str], start: int,
                      end: int) -> dict[str, np.ndarray] | None:
    """The table (bytes ``start:end`` of the file) as float columns, or None if any line
    breaks a rule (then :func:`_parse_table_text` finds which): a 200 MB recording in about
    pandas' own time and in less memory than ``pandas.read_csv`` of the file
    (benchmarks/bench_dataset_load.py).

    Every line must hold ``len(names)`` values. pandas refuses a line with more; a blank line
    becomes a row without a time; a line with fewer values gets NaN, a missing sample, in the
    rest, the last column at least, so where that column holds NaN the commas are counted
    too: ``len(names) − 1`` on every line, unless another has more (refused).
    """
    # Spaces after the commas (a hand-edited file) need pandas' slower skipinitialspace: it
    # is tried only when the plain read fails (a value it cannot read, such as " nan").
    for spaces in (False, True):
        try:
            table = _read_csv(path, start, end, names, spaces)
            break
        except (ValueError, pd.errors.ParserError, UnicodeDecodeError):
            table = None
    if table is None:
        return None
    arrays = {col: table[col].to_numpy(dtype=float) for col in names}
    del table
    if not np.isfinite(arrays["t"]).all() or any(np.isinf(a).any() for a in arrays.values()):
        return None
    if np.isnan(arrays[names[-1]]).any():   # a short line lacks the last value at least
        commas, lines = _commas_and_lines(path, start, end)
        if lines != arrays["t"].size or commas != lines * (len(names) - 1):
            return None
    return arrays


def _read_csv(path: Path, start: int, end: int, names: list[str],
              spaces: bool) -> pd.DataFrame:
    """pandas' C parser on bytes ``start:end`` of the file, every value a float, only
    labkit's spellings of nan missing; raises what pandas raises."""
    with _open_regular(path) as file:
        # One thread: pandas' parallel reader (3.x) holds every chunk and then their
        # concatenation, twice the memory, for a gain a busy 2-core machine never sees.
        with pd.option_context("mode.max_threads", 1):
            return pd.read_csv(_Slice(file, start, end), header=None, names=names,
                               dtype=np.float64, engine="c", keep_default_na=False,
                               na_values=_NAN_TEXT, index_col=False, skipinitialspace=spaces,
                               skip_blank_lines=False, encoding="utf-8", on_bad_lines="error")


def _parse_table_text(body: bytes, names: list[str], path: Path,
                      header_line: int) -> dict[str, np.ndarray]:
    """The table line by line, raising DatasetError at the first line or cell that breaks
    a rule (the slow path, for a file :func:`_parse_table_fast` refused)."""
    try:
        rows = body.decode("utf-8").split("\n")
    except UnicodeDecodeError as exc:
        raise DatasetError(f"not a UTF-8 text file ({exc.reason})", path=path,
                           line=header_line + 1 + body.count(b"\n", 0, exc.start)) from None
    rows = [row.rstrip("\r") for row in rows]
    # Count the values on each line here: pandas silently turns an extra value in the
    # first row into an index column, shifting every column by one.
    for i, row in enumerate(rows):
        if not row.strip():
            raise DatasetError("the line is empty: blank lines are not allowed inside the table",
                               path=path, line=header_line + 1 + i)
        n_values = row.count(",") + 1
        if n_values != len(names):
            raise DatasetError(f"the line has {n_values} values but the header names "
                               f"{len(names)} columns ({', '.join(names)})",
                               path=path, line=header_line + 1 + i)
    try:
        raw = pd.read_csv(io.StringIO("\n".join(rows)), header=None, names=names, dtype=str,
                          keep_default_na=False, skip_blank_lines=False, engine="c")
    except pd.errors.ParserError as exc:
        raise DatasetError(_parser_message(str(exc), header_line), path=path) from None
    arrays = {}
    for col in names:
        text_col = raw[col].str.strip()
        values = pd.to_numeric(text_col, errors="coerce").to_numpy(dtype=float)
        # 'nan' marks a missing sample in a signal column (see the module docstring)
        bad = ~np.isfinite(values)
        if col != "t":
            bad &= (text_col.str.lower() != "nan").to_numpy()
        bad = np.flatnonzero(bad)
        if bad.size:
            i = int(bad[0])
            cell = text_col.iloc[i]
            what = ("is empty (write nan for a missing sample)" if cell == "" else
                    f"is {cell!r}, not a finite number" if cell.lower() in ("nan", "inf", "-inf")
                    else f"is {cell!r}, not a number")
            raise DatasetError(f"the value {what}", path=path, line=header_line + 1 + i,
                               column=col)
        arrays[col] = values
    return arrays


def _header_json(value) -> str:
    """A metadata value as one line of JSON: the line breaks a reader may split on
    (U+0085, U+2028, U+2029) escaped; NaN and infinities refused (not JSON)."""
    text = json.dumps(value, ensure_ascii=False, allow_nan=False)
    return text.replace("\x85", "\\u0085").replace("\u2028", "\\u2028").replace(
        "\u2029", "\\u2029")


def _reject_constant(name: str):
    raise ValueError(f"{name} is not a JSON number (write a finite number, or null)")


def _parse_header_line(line: str, path: Path, number: int) -> dict:
    content = line[1:].strip()
    if not content:
        return {}
    key, sep, value = content.partition(":")
    if not sep or not key.strip():
        raise DatasetError(f"metadata lines must read '# key: value', got {line!r}",
                           path=path, line=number)
    try:
        return {key.strip(): json.loads(value, parse_constant=_reject_constant)}
    except json.JSONDecodeError as exc:
        raise DatasetError(f"the value of '{key.strip()}' is not valid JSON ({exc.msg}): "
                           f"{value.strip()[:80]!r}", path=path, line=number) from None
    except ValueError as exc:  # NaN, Infinity
        raise DatasetError(f"the value of '{key.strip()}': {exc}", path=path,
                           line=number) from None
    except RecursionError:
        raise DatasetError(f"the value of '{key.strip()}' is nested too deeply to be metadata",
                           path=path, line=number) from None


def _check_names(names: list[str], path, line: int) -> None:
    seen = set()
    for name in names:
        if not name:
            raise DatasetError("a column has no name", path=path, line=line)
        if name in seen:
            raise DatasetError(f"column '{name}' appears twice", path=path, line=line)
        seen.add(name)
    missing = [c for c in _REQUIRED if c not in names]
    if missing:
        unknown = [c for c in names if c not in ("t", "u", "y", "r")]
        hint = f" (found {', '.join(repr(c) for c in unknown)} instead)" if unknown else ""
        raise DatasetError(f"missing required column(s) {', '.join(missing)}: a dataset needs "
                           f"t (time), u (input) and y (output){hint}", path=path, line=line)
    if names[0] != "t":
        raise DatasetError(f"the first column must be 't' (time), got '{names[0]}'",
                           path=path, line=line)


def _check_columns(columns: dict, units, *, path, first_line) -> dict[str, np.ndarray]:
    """Lengths, finiteness, time order and uniformity, units. Returns float arrays."""
    if not isinstance(units, dict):
        raise DatasetError("metadata 'units' must map every column to its unit, e.g. "
                           '{"t": "s", "u": "V", "y": "rad/s"}', path=path)
    arrays = {}
    n = None
    for name, values in columns.items():
        a = np.asarray(values, dtype=float)
        if a.ndim != 1:
            raise DatasetError(f"must be 1-D, got shape {a.shape}", path=path, column=name)
        if n is None:
            n = a.size
        elif a.size != n:
            raise DatasetError(f"has {a.size} samples but 't' has {n}", path=path, column=name)
        # NaN marks a missing sample of a signal; time and infinities are never allowed
        if not np.isfinite(a).all() if name == "t" else np.isinf(a).any():
            bad = np.flatnonzero(~np.isfinite(a) if name == "t" else np.isinf(a))  # only then
            need = "times must be finite" if name == "t" else \
                "values must be finite (nan marks a missing sample)"
            raise DatasetError(f"sample {bad[0]} is {a[bad[0]]}: {need}",
                               path=path, column=name,
                               line=None if first_line is None else first_line + int(bad[0]))
        arrays[name] = a
        unit = units.get(name)
        allowed = UNITS["time"] if name == "t" else UNITS["signal"]
        if unit is None:
            raise DatasetError(f"has no unit in the metadata 'units' (add \"{name}\": ...)",
                               path=path, column=name)
        if name == "t" and unit not in allowed:
            raise DatasetError(f"time must be in seconds (\"t\": \"s\"), got {unit!r}",
                               path=path, column=name)
        if unit not in allowed:
            raise DatasetError(f"unit {unit!r} is not one labkit knows; use one of "
                               f"{', '.join(allowed)}", path=path, column=name)
    if n is None or n < 2:
        raise DatasetError(f"needs at least 2 samples, got {n or 0}", path=path)
    t = arrays["t"]
    shortest, longest = check.step_range(t)
    if longest <= shortest * (1.0 + _TIME_RTOL) and shortest > 0:
        return arrays   # every step is then within _TIME_RTOL of the median, whatever it is
    steps = np.diff(t)   # only for a recording that breaks a rule: find where
    if shortest <= 0:
        k = int(np.flatnonzero(steps <= 0)[0]) + 1
        raise DatasetError(f"time must increase: t = {t[k]:.10g} s follows {t[k - 1]:.10g} s",
                           path=path, column="t",
                           line=None if first_line is None else first_line + k)
    dt = float(np.median(steps))  # the mean would be pulled off by the bad step itself
    off = np.flatnonzero(np.abs(steps - dt) > _TIME_RTOL * dt)
    if off.size:
        k = int(off[0]) + 1
        raise DatasetError(f"samples must be uniform: the step to t = {t[k]:.10g} s is "
                           f"{steps[k - 1]:.6g} s, but the usual (median) step is {dt:.6g} s "
                           "(labkit does not resample; fix or split the recording)",
                           path=path, column="t",
                           line=None if first_line is None else first_line + k)
    return arrays


def _parser_message(message: str, header_line: int) -> str:
    # pandas: "Error tokenizing data. C error: Expected 4 fields in line 7, saw 5"
    m = re.search(r"Expected (\d+) fields in line (\d+), saw (\d+)", message)
    if not m:
        return f"the table could not be read: {message}"
    expected, line, saw = (int(g) for g in m.groups())
    return (f"line {header_line + line} has {saw} values but the header names {expected} "
            "columns")


def _header_line_of(lines: list[str], key: str) -> int | None:
    for i, line in enumerate(lines):
        if not line.startswith("#"):
            return None
        if line[1:].strip().startswith(key + ":"):
            return i + 1
    return None


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


_MUST_BE_FINITE = "must be finite (nan marks a missing sample; a time is never missing)"


def _not_a_number(v) -> bool:
    """A value a recording cannot hold: a string (``"2"``, which ``float`` would take), a bool,
    anything but a real number."""
    return isinstance(v, str | bytes | bool | np.bool_) or not isinstance(v, numbers.Real)


def _fmt(v: float) -> str:
    return format(float(v), ".10g").replace("e+", "e")


def _round_time(x: float) -> float:
    """A sample time as written: 10 significant digits (0.001, not 0.0009999999999)."""
    return float(format(x, ".10g")) if math.isfinite(x) else x
