"""labkit's identification on real data from a real machine: the EMPS benchmark.

Skipped, saying why, when no copy of the benchmark is beside the project.
"""

from __future__ import annotations

import numpy as np
import pytest

from labkit.data import EMPS_URL, emps_folder, load
from labkit.errors import DatasetError
from labkit.identify import arx, fit_percent, narx


@pytest.fixture(scope="module")
def emps():
    try:  # $LABKIT_EMPS (make sets it to ../shared/datasets/emps), data/emps/, the cache
        folder = emps_folder(download=False)
    except DatasetError as exc:
        pytest.skip(f"{exc}: put DATA_EMPS.mat and DATA_EMPS_PULSES.mat (from {EMPS_URL}) in "
                    "data/emps/, or set LABKIT_EMPS to their folder")
    return load("emps", folder=folder), load("emps_pulses", folder=folder)


def test_linear_model_free_run_on_the_test_record(emps):
    est, test = emps
    y_hat = arx(est, 2, 2, 1).simulate(test)
    fit = fit_percent(test.y[20:], y_hat[20:])
    # The benchmark's protocol: train on DATA_EMPS, free run on DATA_EMPS_PULSES, skip 20.
    assert 75.0 < fit < 95.0, fit


def test_nonlinear_model_runs_and_is_scored_on_the_test_record(emps):
    est, test = emps
    model = narx(est, ny=2, nu=2, degree=2)
    y_hat = model.simulate(test)
    assert np.all(np.isfinite(y_hat))
    fit = fit_percent(test.y[20:], y_hat[20:])
    # Worse than the linear model on this integrating closed-loop record (notebook 03 says
    # why); still far better than predicting the mean.
    assert 30.0 < fit < fit_percent(test.y[20:], arx(est, 2, 2, 1).simulate(test)[20:])


def test_the_physical_model_beats_the_benchmarks_reference_fit(emps):
    """The grey-box rigid-axis model (the benchmark's own model class), IDIM-LS then output
    error on DATA_EMPS, free run on DATA_EMPS_PULSES: the reference physical model reaches
    about 88.8 % (RMSE 9.24 mm); labkit's must reach 90 % and beat ARX."""
    from labkit.identify import fit_rigid_axis

    est, test = emps
    model = fit_rigid_axis(est, gtau=est.rig["gtau_N_per_V"])
    y_hat = model.simulate(test)
    fit = fit_percent(test.y[20:], y_hat[20:])
    rmse_mm = 1e3 * np.sqrt(np.mean((test.y[20:] - y_hat[20:]) ** 2))
    assert fit >= 90.0 and rmse_mm < 9.24, (fit, rmse_mm)
    assert fit > fit_percent(test.y[20:], arx(est, 2, 2, 1).simulate(test)[20:])
    assert 80 < model.M < 110 and model.Fc > 0  # physical values (kg, N)
