"""labkit.tuning.p_sweep: P-only loops over a grid of gains, where oscillation starts."""

from __future__ import annotations

import math

import control as ct
import numpy as np
import pytest

from labkit.models import DCMotor
from labkit.tuning import DIVERGES, SETTLES, SUSTAINED, p_sweep, ultimate_gain

CUBIC = ct.tf([1.0], [1.0, 3.0, 3.0, 1.0])       # 1/(s+1)^3: Ku = 8, ωu = √3
MOTOR = DCMotor.preset("datadriven_pmdc")         # 1000/(s² + 11 s + 1010)


def test_p_sweep_classifies_known_gains():
    t = np.linspace(0, 60, 6001)
    sweep = p_sweep(CUBIC, [4.0, 8.0, 12.0], t=t)
    assert sweep.status.tolist() == [SETTLES, SUSTAINED, DIVERGES]
    assert sweep.growth[0] < 1 < sweep.growth[2]
    assert sweep.growth[1] == pytest.approx(1.0, abs=0.01)
    assert sweep.period[1] == pytest.approx(2 * math.pi / math.sqrt(3), rel=0.02)


def test_p_sweep_estimates_ku_between_gains():
    t = np.linspace(0, 60, 6001)
    sweep = p_sweep(CUBIC, np.arange(1.0, 13.0, 1.5), t=t)     # 8 itself is not in the grid
    assert 8.0 not in sweep.kps
    assert sweep.Ku == pytest.approx(8.0, rel=0.03)
    assert sweep.Tu == pytest.approx(2 * math.pi / math.sqrt(3), rel=0.03)
    assert "interpolated" in sweep.message
    assert len(sweep.table()) == sweep.kps.size


def test_p_sweep_with_a_sampled_controller_matches_the_sampled_model():
    model = ultimate_gain(MOTOR, Ts=0.01)
    sweep = p_sweep(MOTOR, np.linspace(0.5, 4.0, 15), t=np.arange(0, 3, 1e-3),
                    controller_ts=0.01)
    assert sweep.Ku == pytest.approx(model.Ku, rel=0.03)
    assert sweep.Tu == pytest.approx(model.Tu, rel=0.05)


def test_p_sweep_with_a_delay_matches_the_delayed_model():
    sweep = p_sweep(MOTOR, np.linspace(0.2, 2.0, 10), t=np.arange(0, 2, 1e-4), delay=0.01)
    assert sweep.Ku == pytest.approx(1.138, rel=0.03)


def test_p_sweep_of_a_loop_that_runs_away_without_oscillating_has_no_tu():
    """A motor wired backwards (negative gain): above kp = 0.5 the loop's real pole is in
    the right half-plane; there is no cycle, and the sweep says so instead of "Tu ≈ nan"."""
    sweep = p_sweep(ct.tf([-2.0], [0.5, 1.0]), [0.1, 0.3, 1.0, 2.0], t=np.linspace(0, 10, 2001))
    assert sweep.status.tolist() == [SETTLES, SETTLES, DIVERGES, DIVERGES]
    assert sweep.Ku == 1.0 and math.isnan(sweep.Tu)
    assert "diverges without oscillating from kp ≈ 1" in sweep.message
    assert "nan" not in sweep.message
    with pytest.raises(ValueError, match="no Ziegler–Nichols gains: the loop diverges"):
        sweep.ziegler_nichols("PI")


def test_p_sweep_that_does_not_bracket_ku():
    t = np.linspace(0, 60, 3001)
    low = p_sweep(CUBIC, [1.0, 2.0, 3.0], t=t)
    assert math.isnan(low.Ku) and "raise the largest kp" in low.message
    high = p_sweep(CUBIC, [10.0, 12.0], t=t)
    assert math.isnan(high.Ku) and "start the sweep lower" in high.message
    with pytest.raises(ValueError, match="kps"):
        p_sweep(CUBIC, [0.0, 1.0], t=t)


def test_a_first_order_loop_settles_at_the_closed_forms_final_value_for_every_gain():
    """P control of 1/(s + 1): no oscillation at any gain, y(∞) = kp/(1 + kp); the gains come
    back sorted, and each response is the loop at its gain."""
    t = np.linspace(0, 10, 2001)
    sweep = p_sweep(ct.tf([1.0], [1.0, 1.0]), [4.0, 0.5, 2.0], t=t)
    assert sweep.kps.tolist() == [0.5, 2.0, 4.0]
    assert sweep.status.tolist() == [SETTLES] * 3 and sweep.growth.tolist() == [0.0] * 3
    assert np.isnan(sweep.period).all() and math.isnan(sweep.Ku)
    assert "raise the largest kp" in sweep.message
    for i, kp in enumerate(sweep.kps):
        assert sweep.response(i).y[-1] == pytest.approx(kp / (1 + kp), rel=1e-6)
    table = sweep.table()
    assert list(table.columns) == ["kp", "status", "growth per period", "period (s)"]
    assert table["kp"].tolist() == [0.5, 2.0, 4.0]
    with pytest.raises(ValueError, match="no Ziegler–Nichols gains: no gain in the sweep made "
                                         "the loop oscillate"):
        sweep.ziegler_nichols("PI")


@pytest.mark.parametrize("kps, kwargs, says", [
    ([1.0, np.nan], {}, "kps must be finite and > 0"),
    ([-1.0, 2.0], {}, "kps must be finite and > 0"),
    ([], {}, "kps must be a 1-D array of proportional gains"),
    ([1.0], {"tol": 0.0}, "p_sweep: tol must be > 0"),
    ([1.0], {"delay": -0.1}, "p_sweep: delay must be >= 0"),
    ([1.0], {"delay": 0.01, "pade_order": 0}, "p_sweep: pade_order must be"),
])
def test_a_bad_gain_or_setting_is_refused_naming_it(kps, kwargs, says):
    with pytest.raises(ValueError, match=says):
        p_sweep(CUBIC, kps, t=np.linspace(0, 10, 101), **kwargs)


def test_a_delay_needs_a_linear_continuous_plant():
    t = np.linspace(0, 1, 1001)
    with pytest.raises(ValueError, match=r"Padé approximation, which needs a linear plant; use "
                                         r"plant\.linear\(\)"):
        p_sweep(DCMotor.preset("lab_pmdc_12v"), [0.1], t=t, delay=0.01)
    with pytest.raises(ValueError, match="give a discrete plant its delay as z\\^-d"):
        p_sweep(ct.sample_system(CUBIC, 0.01), [1.0], t=t, delay=0.01)
