"""The test problems of the optimisers' tests (test_ga.py, test_harmony.py, test_result.py).

The control problem is the data-driven paper's: the ITAE of a unit-step PID loop
(derivative filter N = 100 rad/s) on 1000/(s²+11s+1010), 10 s at 10 ms, gains
kp ∈ [0, 100], ki ∈ [0, 120], kd ∈ [0, 10]. Its landscape is multimodal: a narrow
best basin near kp ≈ 0.107, kd ≈ 0.1177 (ki on its upper bound, ITAE 2.74e-4: the
PID zeros nearly cancel the plant's lightly damped poles) and broad local ones near
kp ≈ 3.9, kd ≈ 0.132 (7.32e-4) and kp ≈ 6.75, kd ≈ 0.216 (7.86e-4). Whether 1250
evaluations find the narrow basin is luck for every method, scipy's DE included,
so the comparison with DE is made on the median of five seeds, not on one run.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
from scipy.optimize import differential_evolution

from labkit.controllers import PID
from labkit.models import DCMotor
from labkit.sim import closed_loop_batch

PLANT = DCMotor.preset("datadriven_pmdc").speed_tf()  # 1000/(s²+11s+1010)
T = np.arange(1000) * 0.01
PID_BOUNDS = np.array([[0.0, 100.0], [0.0, 120.0], [0.0, 10.0]])
TEMPLATE = PID(0, 0, 0, N=100.0)


def itae(X: np.ndarray) -> np.ndarray:
    """ITAE of each gain row; unstable loops come back as inf."""
    return closed_loop_batch(PLANT, TEMPLATE, X, T, r=1.0).integral_errors()["itae"]


SHIFT = np.array([0.7, -1.3, 2.1, -0.4])


def shifted_sphere(X: np.ndarray) -> np.ndarray:
    return np.sum((X - SHIFT[: X.shape[1]]) ** 2, axis=1)


def rosenbrock(X: np.ndarray) -> np.ndarray:
    return np.sum(100.0 * (X[:, 1:] - X[:, :-1] ** 2) ** 2 + (1.0 - X[:, :-1]) ** 2, axis=1)


def run_de(objective, bounds, budget: int, seed: int):
    """scipy's DE, vectorised, with popsize/maxiter giving at most ``budget`` evaluations."""
    bounds = np.asarray(bounds, float)
    d = len(bounds)
    popsize = math.ceil(50 / d)                      # about 50 per generation, like the GA
    maxiter = budget // (popsize * d) - 1            # generation 0 is the initial population
    with warnings.catch_warnings():                  # 'vectorized' overrides updating='immediate'
        warnings.simplefilter("ignore", UserWarning)
        res = differential_evolution(lambda x: objective(x.T), bounds, vectorized=True,
                                     popsize=popsize, maxiter=maxiter, polish=False, seed=seed,
                                     tol=0.0)
    assert res.nfev <= budget
    return res


class Recorder:
    """Wraps an objective and keeps every X it was called with."""

    def __init__(self, objective):
        self.objective, self.calls = objective, []

    def __call__(self, X):
        self.calls.append(np.array(X, copy=True))
        return self.objective(X)

    @property
    def rows(self) -> np.ndarray:
        return np.concatenate(self.calls)
