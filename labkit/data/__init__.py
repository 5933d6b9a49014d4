"""Recordings: the file format, the ones shipped in ``data/``, public benchmarks.

* :func:`load` (a name from :func:`list_datasets`, or a path) → :class:`Dataset`; the
  shipped recordings are in :data:`DATA_DIR`, the public benchmarks (:data:`PUBLIC`: EMPS) are
  fetched into a cache by :func:`load_emps`.
* :class:`Dataset` (time ``t``, input ``u``, output ``y``, optional reference ``r``, metadata),
  :class:`DatasetWriter` (a recording on disk as it arrives), :func:`read` and
  :func:`read_header`: the format, whose rules are stated in ``data/README.md``; a file that
  breaks them raises :class:`~labkit.errors.DatasetError` naming the file, line and column.
"""

from ._catalogue import list_datasets, load
from ._format import DATA_DIR, FORMAT_VERSION, UNITS, Dataset, DatasetWriter, read, read_header
from ._public import EMPS_URL, PUBLIC, emps_folder, load_emps

__all__ = ["load", "list_datasets", "Dataset", "DatasetWriter", "read", "read_header", "DATA_DIR",
           "UNITS", "FORMAT_VERSION", "PUBLIC", "EMPS_URL", "load_emps", "emps_folder"]
