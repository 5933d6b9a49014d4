"""The one simulation engine: batched matrix exponential, block recursion, plant steppers, and the
one batched metrics implementation, each against an independent computation."""

from __future__ import annotations

import control as ct
import numpy as np
import pytest
from scipy.linalg import expm

import labkit.sim._exact as exact
from labkit._base.linalg import _balance, expm_stack, zoh
from labkit.controllers import PID
from labkit.metrics import step_metrics, step_metrics_batch
from labkit.models import DCMotor, LeadScrewServo
from labkit.models._leadscrew import INCH
from labkit.sim import LoopPlant, closed_loop, closed_loop_batch, stepper
from labkit.sim._plant import DivergenceWatch, LeadScrewTable

RNG = np.random.default_rng(20261219)


def _stable_stack(n, nx, m, p):
    A = RNG.normal(size=(n, nx, nx))
    A -= 3 * np.eye(nx) * np.abs(A).sum(axis=-1, keepdims=True)
    return A, RNG.normal(size=(n, nx, m)), RNG.normal(size=(n, p, nx)), RNG.normal(size=(n, p, m))


def _recursion(phi, gam, C, D, u):
    """x⁺ = Φx + Γu, y = Cx + Du, one sample at a time: the definition."""
    n, nx, _ = gam.shape
    x, out = np.zeros((n, nx)), np.empty((n, C.shape[1], u.shape[1]))
    for k in range(u.shape[1]):
        out[:, :, k] = np.einsum("npx,nx->np", C, x) + np.einsum("npm,m->np", D, u[:, k])
        x = np.einsum("nij,nj->ni", phi, x) + np.einsum("nim,m->ni", gam, u[:, k])
    return out


@pytest.mark.parametrize("scale", [1e-6, 1e-2, 1.0, 8.0, 300.0])
def test_the_batched_exponential_equals_scipys_matrix_by_matrix(scale):
    A = RNG.normal(size=(40, 5, 5)) * scale
    A -= scale * 4 * np.eye(5)                       # decaying, so e^A is well scaled
    ours, ref = expm_stack(A), expm(A)
    assert np.max(np.abs(ours - ref)) <= 1e-13 * max(1.0, np.max(np.abs(ref)))


def test_the_batched_exponential_scales_each_matrix_by_its_own_norm():
    small, large = np.diag([-1e-3, -2e-3]), np.array([[-400.0, 50.0], [0.0, -300.0]])
    both = expm_stack(np.stack([small, large]))
    np.testing.assert_allclose(both[0], expm(small), rtol=1e-15, atol=0)
    np.testing.assert_allclose(both[1], expm(large), rtol=1e-12, atol=1e-300)


def test_a_few_matrices_are_balanced_and_exponentiated_as_in_a_stack_bit_for_bit():
    """A few loops take a pure-Python balancing (numpy's overhead is most of their cost); a
    harmony search must still give the same numbers as before, so the two agree exactly —
    on companion forms spanning many decades, zeros, 1×1, and sums past numpy's 8-way split."""
    rng = np.random.default_rng(7)
    for trial in range(60):
        m = int(rng.integers(1, 20))
        a = rng.standard_normal((m, m)) * 10.0 ** rng.uniform(-8, 8, (m, m))
        a[rng.random((m, m)) < 0.3] = 0.0
        if trial % 5 == 0:
            a = np.round(a)
        # a stack of 40 takes numpy's path, each matrix alone the Python one
        others = rng.standard_normal((39, m, m)) * 10.0 ** rng.uniform(-4, 4, (39, m, m))
        stack = np.concatenate([a[None], others])
        many, one = _balance(stack), _balance(a[None])
        assert np.array_equal(many[0][0], one[0][0]) and np.array_equal(many[1][0], one[1][0])
        small = -1e-3 * stack @ stack.transpose(0, 2, 1) - np.eye(m)
        assert np.array_equal(expm_stack(small)[:5], expm_stack(small[:5]))
    # a wild candidate's loop: entries from 1e-300 to 1e300, infinities, NaN
    wild = np.array([[1e300, 1e-300, 0.0], [1e-300, -1e300, 1e300], [3.0, 1e-300, 1.0]])
    for a in (wild, wild.T, np.where(wild > 1e299, np.inf, wild), np.full((3, 3), np.nan)):
        with np.errstate(all="ignore"):
            many, one = _balance(np.concatenate([a[None]] * 40)), _balance(a[None])
        assert np.array_equal(many[0][0], one[0][0], equal_nan=True)
        assert np.array_equal(many[1][0], one[1][0], equal_nan=True)


def test_the_balancings_power_of_two_is_numpys_for_every_ratio():
    """math's log2 decides only away from half-integers of log2(r)/2; exact powers of two
    (which land on them), extremes, 0, inf and NaN take numpy's own expression."""
    from labkit._base.linalg import _power_of_two

    rng = np.random.default_rng(3)
    ratios = np.concatenate([10.0 ** rng.uniform(-300, 300, 5000),
                             2.0 ** np.arange(-1074, 1024, dtype=float),
                             np.nextafter(2.0 ** np.arange(-60, 61, dtype=float), np.inf),
                             np.nextafter(2.0 ** np.arange(-60, 61, dtype=float), 0.0),
                             [0.0, np.inf, np.nan, 5e-324, 1.7e308]])
    with np.errstate(all="ignore"):
        expected = 2.0 ** np.round(0.5 * np.log2(ratios))
    got = np.array([_power_of_two(float(r)) for r in ratios])
    assert np.array_equal(got, expected, equal_nan=True)


@pytest.mark.parametrize("L", [1, 3, 7, 16, 50])
def test_block_recursion_equals_the_sample_by_sample_recursion(monkeypatch, L):
    A, B, C, D = _stable_stack(6, 4, 2, 3)
    phi, gam = zoh(A, B, 1e-2)
    K = 123                                         # not a multiple of any block length
    u = np.stack([np.sin(np.arange(K) / 7.0), np.where(np.arange(K) > 40, 0.3, 0.0)])
    monkeypatch.setattr(exact, "_block_length", lambda n, k: L)
    got = exact.lti_response(phi, gam, C, D, u)
    np.testing.assert_allclose(got, _recursion(phi, gam, C, D, u), rtol=1e-11, atol=1e-12)


def test_block_recursion_skips_zero_inputs_and_keeps_the_shape():
    A, B, C, D = _stable_stack(3, 2, 2, 2)
    phi, gam = zoh(A, B, 1e-2)
    u = np.zeros((2, 9))
    assert exact.lti_response(phi, gam, C, D, u).shape == (3, 2, 9)
    assert not exact.lti_response(phi, gam, C, D, u).any()


@pytest.mark.parametrize("n", [1, 7, 300])
def test_closed_loop_batch_agrees_with_python_control_at_every_batch_size(n):
    motor = DCMotor.preset("datadriven_pmdc")
    gains = RNG.uniform([1.0, 1.0, 0.0], [100.0, 120.0, 1.0], size=(n, 3))
    t = np.arange(0, 0.5, 1e-3)
    batch = closed_loop_batch(motor, PID(0, 0, 0, N=100.0), gains, t)
    for i in {0, n // 2, n - 1}:
        loop = ct.feedback(PID(*gains[i], N=100.0).tf() * motor.speed_tf(), 1)
        ref = ct.forced_response(loop, t, np.ones_like(t)).outputs
        np.testing.assert_allclose(batch.y[i], ref, rtol=1e-8, atol=1e-9)


def test_a_wildly_unstable_row_is_masked_and_leaves_the_others_alone():
    motor = DCMotor.preset("datadriven_pmdc")
    t = np.arange(0, 2.0, 1e-3)
    gains = np.array([[2.0, 30.0, 0.0], [-1e4, -1e5, 0.0], [1.0, 10.0, 0.001]])
    with np.errstate(all="raise"):                     # no floating-point warning escapes
        batch = closed_loop_batch(motor, PID(0, 0, 0, N=100.0), gains, t)
    assert batch.stable.tolist() == [True, False, True]
    assert np.isnan(batch.y[1, -1]) and "unstable" in batch.messages[1]
    for i in (0, 2):
        alone = closed_loop(motor, PID(*gains[i], N=100.0), t)
        np.testing.assert_allclose(batch.y[i], alone.y, rtol=1e-12, atol=1e-14)


# ------------------------------------------------------------------------------- steppers
def test_a_delayed_stepper_is_the_plant_shifted_by_whole_steps():
    g = ct.tf([5.0], [0.1, 1.0])
    plain, late = stepper(g, 2, 1e-3), stepper(g, 2, 1e-3, delay_steps=4)
    u = np.array([1.0, -2.0])
    y_plain, y_late = [], []
    for _ in range(30):
        y_plain.append(plain.output().copy())
        y_late.append(late.output().copy())
        plain.advance(u)
        late.advance(u)
    np.testing.assert_allclose(np.array(y_late)[4:], np.array(y_plain)[:-4], rtol=1e-15)
    assert not np.any(np.array(y_late)[:5])


def test_the_lead_screw_table_waits_in_the_backlash_before_it_moves():
    servo = LeadScrewServo()
    table = LeadScrewTable(servo, 1, 1e-4)
    half = servo.backlash / INCH / 2
    nut = 0.0
    while nut < 0.5 * half:                            # the nut moves, the table not yet
        table.advance(np.array([5.0]))
        nut = table._motor.x[0, 2] * servo.screw_ratio / INCH
    assert table.output()[0] == 0.0
    for _ in range(2000):
        table.advance(np.array([5.0]))
    nut = table._motor.x[0, 2] * servo.screw_ratio / INCH
    assert table.output()[0] == pytest.approx(nut - half, rel=1e-12)


def test_the_divergence_watch_stops_only_the_rows_that_blew_up():
    plant = stepper(ct.tf([1.0], [1.0, -5.0]), 3, 1e-2)   # unstable plant
    watch = DivergenceWatch(3, scale=100.0)
    u = np.array([1.0, 0.0, 1.0])
    for k in range(400):
        y = plant.output()
        watch.check(plant, k * 1e-2, y)
        plant.advance(np.where(watch.alive, u, 0.0))
    assert watch.alive.tolist() == [False, True, False]
    assert watch.messages[1] == "" and "passed 100" in watch.messages[0]
    assert np.all(np.abs(plant.output()) < 100.0)


def test_the_adapter_keeps_an_identified_models_dead_time_apart():
    class Fitted:                                       # what labkit.identify's step fits offer
        delay = 0.02

        def tf(self, pade_order=3):
            base = ct.tf([2.0], [0.05, 1.0])
            return base if pade_order == 0 else base * ct.tf(*ct.pade(self.delay, pade_order))

    loop = LoopPlant.of(Fitted())
    rational, delay = loop.rational()
    assert delay == 0.02 and rational.den[0][0].size == 2   # no Padé inside
    assert loop.a.shape[0] == 4                             # simulated with its Padé (1 + 3)
    with pytest.raises(TypeError, match="plant must be a labkit DCMotor"):
        LoopPlant.of("a motor")


# -------------------------------------------------------------------------------- metrics
def test_batched_metrics_are_the_scalar_metrics_row_by_row():
    t = np.linspace(0, 3, 601)
    rows = np.stack([1 - np.exp(-2 * t) * np.cos(5 * t),          # overshoots
                     3.0 - 2.0 * (1 - np.exp(-t)),                  # a step down from 3 to ~1
                     0.5 * (1 - np.exp(-4 * t)) + 0.02 * np.sin(40 * t),
                     np.where(t > 1, 1.0, 0.0)])                    # a late jump
    batch = step_metrics_batch(t, rows, 1.0)
    for i, y in enumerate(rows):
        one = step_metrics(t, y, 1.0).as_dict()
        for name, value in one.items():
            assert batch[name][i] == pytest.approx(value, rel=1e-12, abs=1e-15, nan_ok=True), \
                (i, name)


def test_a_row_without_a_step_gets_nan_not_an_error():
    t = np.linspace(0, 1, 11)
    batch = step_metrics_batch(t, np.stack([np.ones(11), np.linspace(0, 1, 11)]))
    assert np.isnan(batch["rise_time"][0]) and np.isfinite(batch["rise_time"][1])
    with pytest.raises(ValueError, match="no step"):
        step_metrics(t, np.ones(11))
    with pytest.raises(ValueError, match="shape"):
        step_metrics_batch(t, np.ones(11))


def test_a_metrics_row_has_the_tables_labels_and_units():
    m = step_metrics(np.linspace(0, 2, 2001), 1 - np.exp(-5 * np.linspace(0, 2, 2001)), 1.0)
    assert list(m.row()) == ["rise (ms)", "settling (ms)", "overshoot (%)"]
    assert m.row()["rise (ms)"] == pytest.approx(1e3 * m.rise_time)
    assert m.row("settling_time", "itae", time_unit="s") == {
        "settling (s)": pytest.approx(m.settling_time), "ITAE": pytest.approx(m.itae)}
    with pytest.raises(ValueError, match="no StepMetrics field 'rise'"):
        m.row("rise")
    with pytest.raises(ValueError, match="time_unit"):
        m.row(time_unit="min")


def test_an_ill_scaled_companion_form_is_discretised_as_scipy_does():
    """A 5th-order Padé at 10 ms: companion-form entries spanning 17 decades. The batched
    exponential balances each matrix first; the discretised system's step response (what a
    simulation sees) equals scipy's."""
    g = DCMotor.preset("datadriven_pmdc").speed_tf() * ct.tf(*ct.pade(0.01, 5))
    sys = ct.ss(g)
    a, b, c = (np.asarray(x, float) for x in (sys.A, sys.B, sys.C))
    assert np.ptp(np.log10(np.abs(a[a != 0]))) > 15          # the trap is there
    h = np.array([1e-4, 1e-3, 1e-2])
    big = np.zeros((3, 8, 8))
    big[:, :7, :7], big[:, :7, 7] = a * h[:, None, None], b[:, 0] * h[:, None]
    ours, ref = expm_stack(big), expm(big)
    for e_ours, e_ref in zip(ours, ref, strict=True):
        steps = []
        for e in (e_ours, e_ref):
            x, y = np.zeros(7), []
            for _ in range(300):
                y.append(float(c[0] @ x))
                x = e[:7, :7] @ x + e[:7, 7]
            steps.append(np.array(y))
        np.testing.assert_allclose(steps[0], steps[1], rtol=1e-7, atol=1e-8)  # scale ~1


def test_a_delayed_loop_batch_agrees_with_python_control():
    delayed = DCMotor.preset("datadriven_pmdc").speed_tf() * ct.tf(*ct.pade(0.01, 5))
    t = np.arange(0, 1.0, 1e-4)
    gains = np.array([[0.3, 5.0, 0.0], [0.9, 2.0, 0.001]])
    batch = closed_loop_batch(delayed, PID(0, 0, 0, N=100.0), gains, t)
    for i, g in enumerate(gains):
        # connected as state spaces: multiplying the polynomials first loses 7 digits here
        loop = ct.feedback(ct.ss(PID(*g, N=100.0).tf()) * ct.ss(delayed), 1)
        ref = ct.forced_response(loop, t, np.ones_like(t)).outputs
        np.testing.assert_allclose(batch.y[i], ref, rtol=1e-7, atol=1e-8)


def test_a_diverged_row_has_no_metrics_and_leaves_the_others_alone():
    t = np.linspace(0, 1, 101)
    good = 1 - np.exp(-5 * t)
    blown = good.copy()
    blown[60:] = np.nan                              # how the simulators mask a divergence
    batch = step_metrics_batch(t, np.stack([good, blown, np.full(101, np.inf)]), 1.0)
    for name, values in batch.items():
        assert np.isnan(values[1:]).all(), name      # not a settling time of 0
        assert values[0] == pytest.approx(step_metrics(t, good, 1.0).as_dict()[name],
                                          nan_ok=True), name
