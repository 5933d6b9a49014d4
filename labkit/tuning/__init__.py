"""Controller tuning: rules from a model or an experiment, and optimisers over a batched cost.

=====================================  ==============================================
``ultimate_gain(plant, delay=...)``    Ku, Tu (and ω180) from the model's phase crossover
``relay_test(plant, amplitude=...)``   Ku, Tu from a simulated relay experiment
``relay_from_data(dataset)``           Ku, Tu from a recorded relay experiment (the rig's)
``p_sweep(plant, kps, t=...)``         P-only loops for many gains: where oscillation starts
``reaction_curve(t, y)``               K, L, T from an open-loop step (inflection tangent)
``ziegler_nichols(Ku, Tu, kind)``      closed-loop ZN (classic, the paper's table, Tyreus–Luyben)
``ziegler_nichols_open_loop(K, L, T)`` open-loop ZN from a reaction curve
``simc(K, tau, theta)``                Skogestad's SIMC for a first-order-plus-dead-time plant
``pid_objective(plant, t, cost=...)``  batched PID cost (IAE, ISE, ITAE, eq. 20) for optimisers
``cascade_objective(servo, t, ...)``   the same for the lead-screw cascade's parameters
``ga(objective, bounds)``              real-coded genetic algorithm
``harmony_search(objective, bounds)``  harmony search
=====================================  ==============================================

The optimisers know nothing of control: they minimise any objective that maps
a population array (one candidate per row) to one cost per row.
"""

from ._cascade_objective import CascadeObjective, cascade_objective
from ._ga import ga
from ._harmony import harmony_search
from ._objectives import (
    COSTS,
    STRUCTURES,
    UNSETTLED_COST,
    UNSTABLE_COST,
    BatchObjective,
    Evaluation,
    Objective,
    eq20_score,
    eq20_weights,
    pid_objective,
    step_cost,
)
from ._p_sweep import DIVERGES, SETTLES, SUSTAINED, SweepResult, p_sweep
from ._relay import RelayResult, relay_from_data, relay_test
from ._repeat import planned_evaluations, repeat
from ._result import OptimResult
from ._ziegler_nichols import (
    ZN_RULES,
    PIDGains,
    ReactionCurve,
    UltimateGain,
    reaction_curve,
    simc,
    ultimate_gain,
    ziegler_nichols,
    ziegler_nichols_open_loop,
)

__all__ = [
    # rules and experiments
    "ultimate_gain", "UltimateGain",
    "relay_test", "relay_from_data", "RelayResult", "p_sweep", "SweepResult",
    "SETTLES", "SUSTAINED", "DIVERGES",
    "reaction_curve", "ReactionCurve",
    "ziegler_nichols", "ziegler_nichols_open_loop", "simc", "PIDGains", "ZN_RULES",
    # costs
    "pid_objective", "cascade_objective", "Objective", "CascadeObjective", "BatchObjective",
    "Evaluation", "step_cost", "eq20_score", "eq20_weights",
    "COSTS", "STRUCTURES", "UNSETTLED_COST", "UNSTABLE_COST",
    # optimisers
    "ga", "harmony_search", "OptimResult", "repeat", "planned_evaluations",
]
