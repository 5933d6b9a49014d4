"""The five source papers (``../shared/seeds/INDEX.md``), one module each, over one base.

=================================  ==============================================================
:mod:`~.comparison`                the base: the paper's value, labkit's and the difference
:mod:`~.npid_leadscrew`  (000)     NPID by harmony search on a lead-screw servo: Tables 2–4
:mod:`~.datadriven_pmdc` (001)     data-driven PMDC models and GA-tuned PID: eqs. 6/8, Tables 5–7
:mod:`~.arduino_pmdc`    (002)     first-principles vs data-driven 12 V PMDC on an Arduino: Table 1
:mod:`~.slide_imc`       (003)     IMC of a linear slide: the prerolling-friction result
:mod:`~.sedc_ga`         (004)     GA-tuned PID of a separately excited motor: Table IV
=================================  ==============================================================

Each ``*_table`` / ``table_*`` function returns a :class:`pandas.DataFrame` with, per row and
quantity, the paper's value, labkit's, and the difference, so notebooks, tests and ``make
report`` show the same numbers computed in one place. Where labkit's side comes from an
optimiser run or a simulation the notebook shows anyway, the function takes that result as an
argument; the set-up it was run with (plant, objective, bounds, reference) is defined beside
it, so the notebook and the report cannot drift apart.
"""

__all__: list[str] = []
