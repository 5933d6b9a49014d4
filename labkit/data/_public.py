"""Public benchmark recordings from real machines, loaded by name with :func:`labkit.data.load`.

EMPS — Electro-Mechanical Positioning System
--------------------------------------------
A prismatic axis driven by a DC motor through a ball screw, in closed loop
under a position controller, with strong Coulomb friction. Published by
A. Janot, M. Gautier and M. Brunot, "Data Set and Reference Models of EMPS",
Workshop on Nonlinear System Identification Benchmarks, Eindhoven, 2019
(cite it wherever the data is used). ``load("emps")`` is the estimation
record (``DATA_EMPS.mat``), ``load("emps_pulses")`` the validation record
with force pulses (``DATA_EMPS_PULSES.mat``); both 24 841 samples at 1 ms:
u = ``vir`` (controller output, V; force = gtau·vir), y = ``qm`` (measured
position, m), r = ``qg`` (reference position, m).

Where the files are looked for, in order: the ``folder`` argument, the
``$LABKIT_EMPS`` folder, ``data/emps/``, the cache ``~/.cache/labkit/emps``
(``$XDG_CACHE_HOME`` honoured); failing all, the benchmark's published zip is
downloaded into the cache. Without a network and without a copy, the error
says where to put the two files.
"""

from __future__ import annotations

import io
import os
import urllib.error
import urllib.request
import zipfile
from pathlib import Path

import numpy as np

from .._base import validate as check
from ._format import DATA_DIR, Dataset, DatasetError

__all__ = ["PUBLIC", "EMPS_URL", "load_emps", "emps_folder"]

EMPS_URL = "http://www.nonlinearbenchmark.org/FILES/BENCHMARKS/EMPS/EMPS.zip"
"""The EMPS benchmark's published archive."""

_EMPS_FILES = {"estimation": "DATA_EMPS.mat", "validation": "DATA_EMPS_PULSES.mat"}
_CITATION = ("A. Janot, M. Gautier and M. Brunot, 'Data Set and Reference Models of EMPS', "
             "Workshop on Nonlinear System Identification Benchmarks, Eindhoven, 2019")


def _cache_dir() -> Path:
    base = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache"))
    return base / "labkit" / "emps"


def emps_folder(folder=None, *, download: bool = True, timeout: float = 20.0) -> Path:
    """The folder holding both EMPS ``.mat`` files, downloading them if allowed.

    Parameters
    ----------
    folder : path, optional
        Looked in first, before the places listed in the module docstring.
    download : bool
        Whether to download the published archive into the cache when no copy is found.
    timeout : float
        Network timeout of the download (s).

    Returns
    -------
    pathlib.Path
        The first folder found holding ``DATA_EMPS.mat`` and ``DATA_EMPS_PULSES.mat``.

    Raises
    ------
    DatasetError
        If no copy is found and the download fails (the message lists the
        places tried and the URL); also if ``folder`` is given and no place
        holds both files (the message names the files ``folder`` lacks), or
        no copy is found and ``download`` is False.
    """
    download = check.flag("download", download, where="emps_folder")
    timeout = check.positive("timeout", timeout, where="emps_folder")
    candidates = [Path(folder)] if folder is not None else []
    if os.environ.get("LABKIT_EMPS"):
        candidates.append(Path(os.environ["LABKIT_EMPS"]))
    candidates += [DATA_DIR / "emps", _cache_dir()]
    for c in candidates:
        if all((c / f).is_file() for f in _EMPS_FILES.values()):
            return c
    if folder is not None:
        missing = [f for f in _EMPS_FILES.values() if not (Path(folder) / f).is_file()]
        raise DatasetError(f"the EMPS folder lacks {', '.join(missing)}", path=folder)
    tried = ", ".join(str(c) for c in candidates)
    if not download:
        raise DatasetError(f"no copy of the EMPS benchmark found (looked in {tried})")
    try:
        with urllib.request.urlopen(EMPS_URL, timeout=timeout) as reply:
            archive = zipfile.ZipFile(io.BytesIO(reply.read()))
    except (urllib.error.URLError, OSError, zipfile.BadZipFile, TimeoutError) as exc:
        raise DatasetError(
            f"the EMPS benchmark is not here and could not be downloaded from {EMPS_URL} "
            f"({exc}). Looked in: {tried}. Put DATA_EMPS.mat and DATA_EMPS_PULSES.mat in one "
            "of those folders, or pass folder=... / set $LABKIT_EMPS") from None
    target = _cache_dir()
    target.mkdir(parents=True, exist_ok=True)
    for member in archive.namelist():
        name = Path(member).name
        if name in _EMPS_FILES.values():
            (target / name).write_bytes(archive.read(member))
    return emps_folder(target, download=False)


def load_emps(part: str = "estimation", *, folder=None, download: bool = True) -> Dataset:
    """One EMPS record as a :class:`~labkit.data.Dataset` (see the module docstring).

    Parameters
    ----------
    part : {"estimation", "validation"}
        ``DATA_EMPS.mat`` or ``DATA_EMPS_PULSES.mat``.
    folder : path, optional
        Where the two ``.mat`` files are.
    download : bool
        Whether to fetch the published archive when no copy is found.

    Returns
    -------
    Dataset
        u = ``vir`` (V), y = ``qm`` (m), r = ``qg`` (m) on a 1 kHz clock; the validation
        record's force pulses (N) as the extra channel ``pulses``; ``gtau``, ``kp`` and
        ``kv`` in ``rig``.

    Raises
    ------
    ValueError
        If ``part`` is neither ``"estimation"`` nor ``"validation"``.
    DatasetError
        If no copy can be found or downloaded (see :func:`emps_folder`), or the file is
        not a readable EMPS record.
    """
    if not isinstance(part, str) or part not in _EMPS_FILES:
        raise ValueError(f"part must be 'estimation' or 'validation', got {part!r}")
    path = emps_folder(folder, download=download) / _EMPS_FILES[part]
    from scipy.io import loadmat  # here: loading a CSV recording needs no scipy.io (0.13 s)

    try:
        mat = loadmat(path)
    except Exception as exc:  # a damaged file makes scipy raise MatReadError,
        # IndexError, TypeError, OSError or ValueError, depending on where it is cut
        raise DatasetError(f"not a readable MATLAB file ({exc})", path=path) from None
    need = ["t", "vir", "qm", "qg", "gtau", "kp", "kv"]
    missing = [k for k in need if k not in mat]
    if missing:
        raise DatasetError(f"missing EMPS variable(s) {', '.join(missing)}", path=path)
    col = {k: np.asarray(mat[k], dtype=float).ravel() for k in ("t", "vir", "qm", "qg")}
    extra, units = {}, {"t": "s", "u": "V", "y": "m", "r": "m"}
    if "pulses_N" in mat:
        extra["pulses"] = np.asarray(mat["pulses_N"], dtype=float).ravel()
        units["pulses"] = "N"
    scalars = {k: float(np.asarray(mat[k]).ravel()[0]) for k in ("gtau", "kp", "kv")}
    # The recorded clock carries float noise (0.00100002 s); the benchmark is 1 kHz.
    t = np.arange(col["t"].size) * 1e-3 + col["t"][0]
    return Dataset(
        t=t, u=col["vir"], y=col["qm"], r=col["qg"], units=units, extra=extra,
        name=f"emps_{part}",
        description=("EMPS electro-mechanical positioning system, closed loop, "
                     f"{part} record"),
        source=f"{_CITATION}; file {path.name}",
        how=f"labkit.data.load_emps({part!r}) from {path}",
        rig={"gtau_N_per_V": scalars["gtau"], "kp": scalars["kp"], "kv": scalars["kv"]},
    )


PUBLIC = {
    "emps": lambda **kw: load_emps("estimation", **kw),
    "emps_pulses": lambda **kw: load_emps("validation", **kw),
}
"""Dataset names served by :func:`labkit.data.load` from public benchmarks."""
