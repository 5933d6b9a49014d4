"""A loop's analysis, one module per lesson, each with its own names (nothing re-exported here).

* :mod:`labkit.analysis.frequency` — frequency response, gain and phase margins, sensitivity,
  lead design for a phase margin (notebook 01a).
* :mod:`labkit.analysis.locus` — the root locus: its geometry, closed-loop poles, the gain for a
  damping ratio (notebook 01b).
* :mod:`labkit.analysis.digital` — the sampled loop: discretised PIDs, the hold's and the
  computation delay's phase lag, aliasing (notebook 01c).
"""

__all__: list[str] = []
