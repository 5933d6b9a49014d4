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

from .._base import validate as check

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
    """Normalised fit (%): 100·(1 − ‖y − ŷ‖/‖y − mean(y)‖).

    Parameters
    ----------
    y : array_like
        Measured output.
    y_hat : array_like
        Model output, same shape and unit as ``y``.

    Returns
    -------
    float
        Fit in percent: 100 is perfect, 0 no better than ``mean(y)``, negative worse.

    Raises
    ------
    ValueError
        If the shapes differ, ``y`` is empty, or ``y`` is constant.
    """
    y, y_hat = _pair(y, y_hat)
    spread = np.linalg.norm(y - y.mean())
    if spread == 0:
        raise ValueError("y is constant: the fit % is undefined")
    return float(100.0 * (1.0 - np.linalg.norm(y - y_hat) / spread))


def mse(y, y_hat) -> float:
    """Mean squared error, in the output's unit squared.

    Parameters
    ----------
    y : array_like
        Measured output.
    y_hat : array_like
        Model output, same shape and unit as ``y``.

    Returns
    -------
    float
        ``mean((y − ŷ)²)`` (output unit²).

    Raises
    ------
    ValueError
        If the shapes differ or ``y`` is empty.
    """
    y, y_hat = _pair(y, y_hat)
    return float(np.mean((y - y_hat) ** 2))


def fpe(residuals, n_params: int) -> float:
    """Akaike's final prediction error from one-step residuals and the parameter count.

    Parameters
    ----------
    residuals : array_like
        One-step prediction errors on the estimation data (output unit).
    n_params : int
        Number of estimated parameters d.

    Returns
    -------
    float
        ``V · (1 + d/N) / (1 − d/N)`` with V the mean squared residual (output unit²).

    Raises
    ------
    ValueError
        If there are not more residuals N than parameters d, or ``n_params`` is not a whole
        number >= 0.
    """
    n_params = check.count("n_params", n_params, 0, where="fpe")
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
        """Free-run output for ``data.u`` (same length as the data).

        Parameters
        ----------
        data : labkit.data.Dataset
            Input ``u`` to drive the model; discrete models take their first
            ``max_lag`` samples of ``y`` as initial conditions.

        Returns
        -------
        ndarray, shape (len(data),)
            Simulated output (the data's output unit).
        """

    @abstractmethod
    def predict(self, data, steps: int = 1) -> np.ndarray:
        """``steps``-ahead prediction from measured outputs (same length as the data).

        Parameters
        ----------
        data : labkit.data.Dataset
            Measured input ``u`` and output ``y``.
        steps : int, default 1
            Prediction horizon (samples), ``>= 1``.

        Returns
        -------
        ndarray, shape (len(data),)
            Predicted output ŷ(k | k − steps) (the data's output unit).
        """

    def free_run(self, data, *, initial: str = "estimate") -> np.ndarray:
        """The free run that :meth:`compare` scores, from the initial conditions it names.

        Parameters
        ----------
        data : labkit.data.Dataset
            Input ``u`` and measured output ``y``.
        initial : {"estimate", "zero"}
            As for :meth:`compare`: a discrete model always starts from its first
            ``max_lag`` measured outputs; a continuous one from the state that best fits
            ``data.y`` (``"estimate"``) or from rest (``"zero"``).

        Returns
        -------
        ndarray, shape (len(data),)
            The simulated output (output unit).
        """
        if initial not in ("estimate", "zero"):
            raise ValueError(f"initial must be 'estimate' or 'zero', got {initial!r}")
        return self.simulate(data)

    def compare(self, data, *, steps: int | None = None,
                initial: str = "estimate") -> dict[str, float]:
        """Fit % and MSE against ``data``: free run by default, k-step ahead if ``steps``.

        Parameters
        ----------
        data : labkit.data.Dataset
            Data to compare with, ideally validation data not used in the fit.
        steps : int, optional
            Prediction horizon (samples) for :meth:`predict`; ``None`` (default)
            compares the free run of :meth:`simulate`.
        initial : {"estimate", "zero"}
            Where the free run starts. ``"estimate"`` (default): in the state the data
            shows — a discrete model (ARX, NARX) from its first ``max_lag`` measured
            outputs, a continuous one (transfer function, step model) from the free
            response that best fits ``data.y`` — so that models of both kinds are compared
            from the same initial conditions (the System Identification Toolbox's
            ``compare`` does the same). ``"zero"``: a continuous model starts at rest; a
            discrete one still needs its ``max_lag`` measured outputs.

        Returns
        -------
        dict of str to float
            ``"fit_percent"`` (%) and ``"mse"`` (output unit²), both over the
            samples after the first ``max_lag``.

        Raises
        ------
        ValueError
            If the measured output is constant there (the fit % is undefined).
        """
        y_hat = self.free_run(data, initial=initial) if steps is None else \
            self.predict(data, steps)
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

    Parameters
    ----------
    data : labkit.data.Dataset or similar
        Object with ``t`` (s), ``u`` and ``y`` attributes.
    name : str, default "data"
        Name used in error messages.
    min_samples : int, default 2
        Fewest samples accepted.

    Returns
    -------
    u, y : ndarray
        Input and output as float arrays.
    Ts : float
        Mean sample time (s); NaN for a single sample.

    Raises
    ------
    ValueError
        If an attribute is missing, not 1-D, of the wrong length or not finite
        (NaN or inf), there are fewer than ``min_samples`` samples, or ``t`` is not
        uniformly sampled and increasing.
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
    """An integer model order or delay ``>= minimum``, or a ``ValueError`` naming it.

    Parameters
    ----------
    name : str
        Name of the argument, for the error message.
    value : int
        The value to check (a Python or numpy integer; not a bool).
    minimum : int, default 0
        Smallest value accepted.

    Returns
    -------
    int
        ``value`` as a Python int.

    Raises
    ------
    ValueError
        If ``value`` is not an integer or is below ``minimum``.
    """
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise ValueError(f"{name} must be an integer, got {value!r}")
    if value < minimum:
        raise ValueError(f"{name} must be >= {minimum}, got {value}")
    return int(value)
