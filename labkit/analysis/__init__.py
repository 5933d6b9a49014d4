"""A loop's analysis, one module per lesson, each with its own names (nothing re-exported here).

* :mod:`labkit.analysis.frequency` — frequency response, gain and phase margins, sensitivity,
  lead design for a phase margin (notebook 01a).
* :mod:`labkit.analysis.locus` — the root locus: its geometry, closed-loop poles, the gain for a
  damping ratio (notebook 01b).
* :mod:`labkit.analysis.digital` — the sampled loop: discretised PIDs, the hold's and the
  computation delay's phase lag, aliasing (notebook 01c).
* :mod:`labkit.analysis.routh` — the Routh–Hurwitz array row by row, and the gains for which a
  loop is stable.
* :mod:`labkit.analysis.steady_state` — system type, error constants, steady-state errors.
* :mod:`labkit.analysis.state_space` — rank tests, pole placement with integral action and
  N̄, observers, LQR (Bryson's rule), the discrete design, the loop at the plant input.
"""

__all__: list[str] = []
