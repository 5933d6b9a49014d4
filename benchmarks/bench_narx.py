"""Polynomial NARX identification: labkit's FROLS vs sysidentpy's FROLS.

Task: a polynomial NARX model with ylag = xlag = 2 (y(k-1), y(k-2), u(k-1),
u(k-2)) and degree 2 — 15 candidate terms with the constant — selected by
forward orthogonal least squares and the error-reduction ratio, parameters by
least squares. Peers, side by side in one run, on the same data:

* ``labkit.identify.narx`` (AIC over the whole selection path, and with a
  fixed number of terms);
* ``sysidentpy.model_structure_selection.FROLS`` with ``LeastSquares()`` (its
  default ``RecursiveLeastSquares`` is about 15× slower), told to keep the same
  number of terms labkit chose, and with its own AIC order selection.

Two datasets: a simulated polynomial NARX system (seeded; 2000 estimation
samples, 1000 held out) and the real DC motor/generator recording published
with SysIdentPy (``../shared/datasets/dcmotor-generator``, every 500th sample:
500 for estimation, 500 held out; skipped with a message if absent).

Prints the fit time (median and p95 of repeats), the speed ratio, and the
free-run fit % on the held-out segment — computed with labkit's ``fit_percent``
for both libraries (sysidentpy's own NRMSE divides by max − min instead).
Aim: sysidentpy's accuracy, at least 3× faster fitting.
Run: ``make bench`` or ``OMP_NUM_THREADS=1 .venv/bin/python benchmarks/bench_narx.py``.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
from _timing import summary, timed

from labkit.data import Dataset
from labkit.identify import fit_percent, narx
from labkit.identify._narx import _name

try:
    from sysidentpy.basis_function import Polynomial
    from sysidentpy.model_structure_selection import FROLS
    from sysidentpy.parameter_estimation import LeastSquares
except ImportError:         # the peer is optional: say how to get it instead of failing
    FROLS = None

LAGS, DEGREE = 2, 2
DCMOTOR = Path(__file__).resolve().parents[2] / "shared" / "datasets" / "dcmotor-generator"


# ------------------------------------------------------------------ the datasets
TRUE_TERMS = ["y(k-1)", "y(k-2)", "u(k-1)", "u(k-2)", "y(k-1)^2", "u(k-1)*y(k-2)"]


def simulated(seed: int = 2025, n_est: int = 2000, n_val: int = 1000,
              burn_in: int = 200) -> tuple[Dataset, Dataset]:
    """A stable polynomial NARX system with white equation noise, random ±1 V input.

    The first ``burn_in`` samples are dropped, so the record does not start
    exactly at rest: sysidentpy 0.9.0's Householder step (``narmax_base.house``)
    takes sign(0) = 0 when a chosen column's first entry is exactly 0 and then
    reports wrong ERR values (on this system started from y = 0 its 2nd term gets
    ERR 0.42 where the true residual-energy reduction is 0.07). That is worth
    knowing, but not what this benchmark measures.
    """
    rng = np.random.default_rng(seed)
    n = burn_in + n_est + n_val
    u = rng.uniform(-1.0, 1.0, n)
    e = 0.02 * rng.standard_normal(n)
    y = np.zeros(n)
    for k in range(2, n):
        y[k] = (0.9 * y[k - 1] - 0.2 * y[k - 2] + 0.3 * u[k - 1] + 0.1 * u[k - 2]
                - 0.05 * y[k - 1] ** 2 + 0.08 * u[k - 1] * y[k - 2] + e[k])
    data = Dataset(t=np.arange(n) * 0.01, u=u, y=y, units={"t": "s", "u": "V", "y": "rad/s"},
                   name="simulated polynomial NARX")
    return data[burn_in:burn_in + n_est], data[burn_in + n_est:]


def dcmotor() -> tuple[Dataset, Dataset] | None:
    """The real DC motor/generator data, every 500th sample, halves for estimation/validation."""
    if not DCMOTOR.is_dir():
        return None
    u = np.loadtxt(DCMOTOR / "x_cc.csv")[::500]
    y = np.loadtxt(DCMOTOR / "y_cc.csv")[::500]
    data = Dataset(t=np.arange(u.size) * 1.0, u=u, y=y, units={"t": "s", "u": "V", "y": "1"},
                   name="dcmotor-generator (every 500th sample)")
    half = u.size // 2
    return data[:half], data[half:]


# --------------------------------------------------------------------- the peers
def sysidentpy_fit(data: Dataset, n_terms: int | None):
    """sysidentpy FROLS: ``n_terms`` fixed, or its AIC order selection if None."""
    model = FROLS(ylag=LAGS, xlag=LAGS, basis_function=Polynomial(degree=DEGREE),
                  estimator=LeastSquares(), order_selection=n_terms is None,
                  info_criteria="aic", n_info_values=15, n_terms=n_terms)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model.fit(X=data.u.reshape(-1, 1), y=data.y.reshape(-1, 1))
    return model


def sysidentpy_free_run(model, data: Dataset) -> np.ndarray:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return model.predict(X=data.u.reshape(-1, 1), y=data.y.reshape(-1, 1)).ravel()


def sysidentpy_one_step(model, data: Dataset) -> np.ndarray:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return model.predict(X=data.u.reshape(-1, 1), y=data.y.reshape(-1, 1),
                             steps_ahead=1).ravel()


def sysidentpy_terms(model) -> list[str]:
    """sysidentpy's regressor codes (0 constant, 100i y(k-i), 200i u(k-i)) as labkit names."""
    out = []
    for row in model.final_model:
        factors = [("y" if c // 1000 == 1 else "u", int(c % 1000)) for c in row if c != 0]
        out.append(_name(factors))
    return out


def free_run_fit(y_hat: np.ndarray, data: Dataset, skip: int) -> float:
    """Fit % of a free run on held-out data, the initial conditions left out."""
    if not np.all(np.isfinite(y_hat)):
        return float("-inf")
    return fit_percent(data.y[skip:], y_hat[skip:])


# ---------------------------------------------------------------------- one case
def compare(name: str, est: Dataset, val: Dataset) -> None:
    ours = narx(est, ny=LAGS, nu=LAGS, degree=DEGREE, criterion="aic")
    k = ours.n_params
    fixed = narx(est, ny=LAGS, nu=LAGS, degree=DEGREE, criterion=None, max_terms=k)
    peer = sysidentpy_fit(est, k)
    peer_aic = sysidentpy_fit(est, None)
    lag = ours.max_lag
    fits = {
        "labkit narx, AIC": free_run_fit(ours.simulate(val), val, lag),
        f"labkit narx, {k} terms": free_run_fit(fixed.simulate(val), val, lag),
        f"sysidentpy FROLS, {k} terms": free_run_fit(sysidentpy_free_run(peer, val), val, lag),
        "sysidentpy FROLS, its AIC": free_run_fit(sysidentpy_free_run(peer_aic, val), val, lag),
    }
    times = {
        "labkit narx, AIC": timed(lambda: narx(est, ny=LAGS, nu=LAGS, degree=DEGREE,
                                               criterion="aic"), repeats=50, warmup=3),
        f"labkit narx, {k} terms": timed(lambda: narx(est, ny=LAGS, nu=LAGS, degree=DEGREE,
                                                      criterion=None, max_terms=k),
                                         repeats=50, warmup=3),
        f"sysidentpy FROLS, {k} terms": timed(lambda: sysidentpy_fit(est, k), repeats=15,
                                              warmup=2),
        "sysidentpy FROLS, its AIC": timed(lambda: sysidentpy_fit(est, None), repeats=5,
                                           warmup=1),
    }
    peer_terms = sysidentpy_terms(peer)
    if set(ours.terms) == set(peer_terms):
        agree = "the same set"
    else:   # e.g. u(k-2) for u(k-2)^2: one column for a 0/5 V binary input (u² = 5u)
        one_ours = ours.predict(est, 1)[lag:]
        one_peer = sysidentpy_one_step(peer, est)[lag:]
        same_span = np.max(np.abs(one_ours - one_peer)) <= 1e-8 * np.max(np.abs(est.y))
        agree = ("a different set spanning the same regressors: equal one-step predictions"
                 if same_span else "a different set")
    print(f"\n{name}: {len(est)} estimation + {len(val)} validation samples, "
          f"{len(ours.candidates)} candidate terms")
    print(f"  labkit chose {k} terms by AIC: {', '.join(ours.terms)}")
    print(f"  sysidentpy told n_terms={k}:  {', '.join(peer_terms)}")
    print(f"    ({agree}); sysidentpy's own AIC kept {len(peer_aic.final_model)} terms")
    print(f"  {'method':30s} {'fit time':>10s}{'':27s} free-run fit % (validation)")
    for label in times:
        print(f"  {label:30s} {summary(times[label])}   {fits[label]:8.3f} %")
    t_peer = np.median(times[f"sysidentpy FROLS, {k} terms"])
    t_peer_aic = np.median(times["sysidentpy FROLS, its AIC"])
    t_fixed = np.median(times[f"labkit narx, {k} terms"])
    t_aic = np.median(times["labkit narx, AIC"])
    diff = fits["labkit narx, AIC"] - fits[f"sysidentpy FROLS, {k} terms"]
    print(f"  speed:    labkit is {t_peer / t_fixed:5.1f}× faster with the same {k} fixed terms, "
          f"{t_peer_aic / t_aic:5.1f}× faster AIC vs AIC")
    print(f"            (labkit's whole AIC path vs sysidentpy's fixed {k} terms: "
          f"{t_peer / t_aic:.1f}×)")
    print(f"  accuracy: labkit − sysidentpy (same {k} terms) = {diff:+.3f} fit-% points")
    print(f"  aim (≥ 3× faster, same fit %): "
          f"{'met' if t_peer / t_fixed >= 3 and diff >= -0.05 else 'NOT met'}")


def main() -> None:
    print(__doc__.splitlines()[0])
    if FROLS is None:
        print("skipped: sysidentpy is not installed (it pins numpy<=2.3.5, so it is not in "
              "environment.txt; `.venv/bin/pip install --no-deps sysidentpy==0.9.0` works)")
        return
    print("aim: match sysidentpy's free-run fit %, at least 3× faster fitting")
    compare("simulated polynomial NARX (seed 2025)", *simulated())
    real = dcmotor()
    if real is None:
        print(f"\ndcmotor-generator: skipped — folder {DCMOTOR} not found "
              "(it is a copy kept outside the project, see ../shared/datasets/README.md)")
    else:
        compare("dcmotor-generator (real rig, every 500th sample)", *real)


if __name__ == "__main__":
    main()
