"""labkit's private base (layer 0): what every layer above may use, importing nothing of labkit.

* :mod:`~labkit._base.validate` — argument checks whose messages name the argument and value.
* :mod:`~labkit._base.linalg` — the zero-order hold and other small linear algebra.
* :mod:`~labkit._base.interrupts` — Ctrl-C that cannot cut a clean-up short.
* :mod:`~labkit._base.computed_once` — the long searches a test run computes once for all its
  processes.
* :mod:`~labkit._base.filelock` — a file lock on every OS.

Private as a package: its modules' names are their API, for labkit only.
"""
