"""What every identified model shares: quality measures and the simulate/predict contract.

Quality measures follow the System Identification Toolbox:

* fit % = 100 · (1 − ‖y − ŷ‖ / ‖y − mean(y)‖)   (``compare``'s NRMSE fit; 100 is perfect,
  0 is no better than the mean, negative is worse);
* MSE = mean((y − ŷ)²);
* FPE (Akaike's final prediction error) = V · (1 + d/N) / (1 − d/N), with V the
  mean squared one-step prediction error on the estimation data, d the number
  of estimated parameters and N the number of samples used.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

__all__ = ["fit_percent", "mse", "fpe", "Model"]


def _pair(y, y_hat) -> tuple[np.ndarray, np.ndarray]:
    y = np.asarray(y, dtype=float)
    y_hat = np.asarray(y_hat, dtype=float)
    if y.shape != y_hat.shape:
        raise ValueError(f"y and y_hat differ in shape: {y.shape} vs {y_hat.shape}")
    if y.size == 0:
        raise ValueError("y is empty")
    return y, y_hat


def fit_percent(y, y_hat) -> float:
    """Normalised fit (%): 100·(1 − ‖y − ŷ‖/‖y − mean(y)‖)."""
    y, y_hat = _pair(y, y_hat)
    spread = np.linalg.norm(y - y.mean())
    if spread == 0:
        raise ValueError("y is constant: the fit % is undefined")
    return float(100.0 * (1.0 - np.linalg.norm(y - y_hat) / spread))


def mse(y, y_hat) -> float:
    """Mean squared error, in the output's unit squared."""
    y, y_hat = _pair(y, y_hat)
    return float(np.mean((y - y_hat) ** 2))


def fpe(residuals, n_params: int) -> float:
    """Akaike's final prediction error from one-step residuals and the parameter count."""
    e = np.asarray(residuals, dtype=float)
    n = e.size
    if n_params >= n:
        raise ValueError(f"FPE needs more samples ({n}) than parameters ({n_params})")
    v = float(np.mean(e ** 2))
    return v * (1 + n_params / n) / (1 - n_params / n)


class Model(ABC):
    """An identified model of one input u and one output y.

    Subclasses implement :meth:`simulate` (free run: the model's own past
    outputs, driven by the data's input) and :meth:`predict` (k steps ahead
    from measured outputs). Convention for discrete models: the first
    ``max_lag`` samples of ``y`` are taken from the data as initial
    conditions, so ``simulate(data)[:max_lag] == data.y[:max_lag]``.
    """

    #: Number of estimated parameters.
    n_params: int = 0
    #: Samples of measured output needed before the model can run.
    max_lag: int = 0

    @abstractmethod
    def simulate(self, data) -> np.ndarray:
        """Free-run output for ``data.u`` (same length as the data)."""

    @abstractmethod
    def predict(self, data, steps: int = 1) -> np.ndarray:
        """``steps``-ahead prediction from measured outputs (same length as the data)."""

    def compare(self, data, *, steps: int | None = None) -> dict[str, float]:
        """Fit % and MSE against ``data``: free run by default, k-step ahead if ``steps``."""
        y_hat = self.simulate(data) if steps is None else self.predict(data, steps)
        k = self.max_lag
        return {"fit_percent": fit_percent(data.y[k:], y_hat[k:]), "mse": mse(data.y[k:],
                                                                               y_hat[k:])}


# ------------------------------------------------------------------ shared input checks
def check_io(data, *, name: str = "data", min_samples: int = 2
             ) -> tuple[np.ndarray, np.ndarray, float]:
    """``(u, y, Ts)`` of a :class:`~labkit.data.Dataset`-like object, checked.

    ``data`` needs ``t``, ``u`` and ``y`` (1-D, same length, finite, uniform
    ``t``). Raises ``ValueError`` naming ``name`` and what is wrong, so every
    identification function reports bad input the same way.
    """
    try:
        t, u, y = (np.asarray(getattr(data, k), dtype=float) for k in ("t", "u", "y"))
    except AttributeError:
        raise ValueError(f"{name} must be a labkit Dataset (with t, u and y), got "
                         f"{type(data).__name__}") from None
    for key, arr in (("t", t), ("u", u), ("y", y)):
        if arr.ndim != 1:
            raise ValueError(f"{name}.{key} must be 1-D, got shape {arr.shape}")
        if arr.size != t.size:
            raise ValueError(f"{name}.{key} has {arr.size} samples but {name}.t has {t.size}")
        bad = np.flatnonzero(~np.isfinite(arr))
        if bad.size and np.isnan(arr[bad]).all():
            rows = ", ".join(map(str, bad[:5])) + (", …" if bad.size > 5 else "")
            count = f"{bad.size} missing sample" + ("s" if bad.size > 1 else "")
            raise ValueError(f"{name}.{key} has {count} (NaN, row{'s' * (bad.size > 1)} {rows}: "
                             "frames lost on the rig link?); identification needs every "
                             "sample: fill them with data.fill_missing() or cut them out "
                             "with data[a:b]")
        if bad.size:
            raise ValueError(f"{name}.{key}[{bad[0]}] is {arr[bad[0]]}: identification needs "
                             "finite data (cut the bad stretch out with data[a:b])")
    if t.size < min_samples:
        raise ValueError(f"{name} has {t.size} samples; this needs at least {min_samples}")
    steps = np.diff(t)
    ts = float((t[-1] - t[0]) / (t.size - 1)) if t.size > 1 else float("nan")
    if t.size > 1 and (np.any(steps <= 0) or np.max(np.abs(steps - ts)) > 1e-3 * ts):
        raise ValueError(f"{name}.t must be uniformly sampled and increasing")
    return u, y, ts


def check_order(name: str, value, *, minimum: int = 0) -> int:
    """An integer model order or delay ``>= minimum``, or a ``ValueError`` naming it."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise ValueError(f"{name} must be an integer, got {value!r}")
    if value < minimum:
        raise ValueError(f"{name} must be >= {minimum}, got {value}")
    return int(value)
