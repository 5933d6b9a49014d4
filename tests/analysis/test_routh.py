"""labkit.analysis.routh: the array against numpy's roots, the stable gains against the locus."""

from __future__ import annotations

import control as ct
import numpy as np
import pytest

from labkit.analysis.locus import locus_geometry
from labkit.analysis.routh import GainRatio, _ratio, gain_routh_rows, routh_table, stable_gains
from labkit.models import DCMotor


def _rhp(poly) -> int:
    return int(np.sum(np.roots(poly).real > 0))


def test_the_textbook_rows():
    """s³ + 2s² + 3s + 10 (Nise, Table 6.2's kind): rows 1 3 / 2 10 / −2 / 10."""
    table = routh_table([1, 2, 3, 10])
    np.testing.assert_allclose(table.rows[0], [1, 3])
    np.testing.assert_allclose(table.rows[1], [2, 10])
    np.testing.assert_allclose(table.rows[2], [-2, 0])
    np.testing.assert_allclose(table.rows[3], [10, 0])
    assert table.unstable_roots == 2 == _rhp([1, 2, 3, 10]) and not table.stable


def test_sign_changes_count_the_right_half_plane_roots_of_random_polynomials():
    rng = np.random.default_rng(28)
    for _ in range(300):
        roots = rng.normal(scale=3.0, size=rng.integers(1, 8))
        pairs = rng.normal(scale=3.0, size=(rng.integers(0, 3), 2))
        poly = np.real(np.poly(np.r_[roots, pairs[:, 0] + 1j * pairs[:, 1],
                                     pairs[:, 0] - 1j * pairs[:, 1]]))
        table = routh_table(poly * rng.uniform(0.5, 2.0))
        assert table.unstable_roots == _rhp(poly), poly
        assert table.stable == (_rhp(poly) == 0)


def test_a_zero_first_entry_takes_epsilon_and_still_counts():
    poly = [1, 2, 2, 4, 11, 10]                        # Nise's ε example: two RHP roots
    table = routh_table(poly)
    assert table.epsilon_rows == (2,) and table.unstable_roots == 2 == _rhp(poly)


def test_a_row_of_zeros_marks_roots_on_the_imaginary_axis():
    poly = np.real(np.poly([1j * np.sqrt(2), -1j * np.sqrt(2), 2j, -2j, -1 + 1j, -1 - 1j]))
    table = routh_table(poly)
    assert table.auxiliary_rows and table.unstable_roots == 0 and not table.stable
    integrator = routh_table([1, 3, 2, 0])             # s(s + 1)(s + 2)
    assert integrator.roots_at_origin == 1 and not integrator.stable


@pytest.mark.parametrize("loop, expected", [
    (ct.tf([1], [1, 3, 3, 1]), [(0.0, 8.0)]),                 # 1/(s + 1)³: K < 8
    (ct.tf([1], [1, 6, 11, 6, 0]), [(0.0, 10.0)]),            # 1/(s(s+1)(s+2)(s+3)): K < 10
    (ct.tf([1, 1], [1, 0, -1]), [(1.0, float("inf"))]),      # (s+1)/(s²−1): K > 1
    (ct.tf([1], [1, 2, 1]), [(0.0, float("inf"))]),          # second order: every K
])
def test_stable_gains_of_textbook_loops(loop, expected):
    got = stable_gains(loop)
    assert len(got) == len(expected)
    for (lo, hi), (lo_e, hi_e) in zip(got, expected, strict=True):
        assert lo == pytest.approx(lo_e, abs=1e-9) and hi == pytest.approx(hi_e, rel=1e-9)


def test_the_lab_motors_stable_gain_range_ends_where_its_root_locus_crosses_the_axis():
    """Notebook 01b's kind of loop: the lab motor's position under a gain K; the locus
    crosses the imaginary axis at the gain margin."""
    motor = DCMotor.preset("lab_pmdc_12v")
    loop = motor.position_tf()
    ((lo, hi),) = stable_gains(loop)
    geometry = locus_geometry(loop)
    assert lo == 0.0 and hi == pytest.approx(min(geometry.crossing_gains), rel=1e-6)
    assert hi == pytest.approx(ct.margin(loop)[0], rel=1e-4)


@pytest.mark.parametrize("bad, said", [([1.0], "degree ≥ 1"), ([1, np.nan, 2], "finite"),
                                       ([0, 0, 3], "constant"), ("s+1", "degree ≥ 1")])
def test_bad_polynomials_say_what_is_wrong(bad, said):
    with pytest.raises(ValueError, match=said):
        routh_table(bad)


def test_stable_gains_refuses_a_discrete_improper_or_zero_loop():
    with pytest.raises(ValueError, match="continuous"):
        stable_gains(ct.tf([1], [1, 0.5], 0.01))
    with pytest.raises(ValueError, match="improper"):
        stable_gains(ct.tf([1, 0, 0], [1, 1]))
    with pytest.raises(ValueError, match="numerator is zero"):
        stable_gains(ct.tf([0], [1, 1]))


def test_the_rows_in_k_are_the_textbooks_and_agree_with_the_numbers_at_each_gain():
    """s(s + 1)(s + 2)(s + 3) + K: s¹ row 6 − 0.6·K (Nise's kind), every entry equal to
    routh_table's at a given K."""
    loop = ct.tf([1], [1, 6, 11, 6, 0])
    rows = gain_routh_rows(loop)
    assert [str(r[0]) for r in rows] == ["1", "6", "10", "6 − 0.6·K", "K"]
    assert str(rows[0][2]) == "K" and rows[1][2](3.0) == 0.0
    for k in (0.5, 4.0, 9.9, 12.0):
        numbers = routh_table(np.polyadd([1, 6, 11, 6, 0], [k])).rows
        np.testing.assert_allclose([[e(k) for e in row] for row in rows], numbers, atol=1e-9)


def test_a_ratio_in_k_cancels_common_factors_and_prints_its_denominator():
    """The PI position loop: the s¹ entry is a ratio, (b K − a K²)/(K₀ − K); the s⁰ entry's
    common factors cancel to a polynomial."""
    motor = DCMotor.preset("lab_pmdc_12v")
    loop = ct.tf([1, 10], [1, 0]) * motor.position_tf()
    rows = gain_routh_rows(loop)
    s1, s0 = rows[3][0], rows[4][0]
    assert s1.denominator.size == 2 and s1.denominator[0] == -1.0 and s1.denominator[1] > 0
    assert str(s1).endswith(" − K)") and str(s1).startswith("(")
    assert s0.denominator.size == 1 and s0.numerator.size == 2
    assert "/(" in str(s1) and "/(" not in str(s0)
    for k in (1.0, 30.0, 50.0):
        poly = np.polyadd(loop.den[0][0], k * np.asarray(loop.num[0][0]))
        np.testing.assert_allclose(s1(k), routh_table(poly).rows[3][0], rtol=1e-7)
    assert GainRatio(np.array([-2.0, 0.0, 1.0]), np.ones(1)).text(3) == "1 − 2·K²"
    rounded = _ratio([3.0, 1e-13], [2.0, 1e-14 - 4.0])   # (3K + 1e-13)/(2K − 4): rounding's
    assert str(rounded) == "(−1.5·K)/(2 − K)"             # residue is K = 0, not a term
    assert GainRatio(np.zeros(1), np.ones(1)).text() == "0"


def test_the_rows_in_k_refuse_what_stable_gains_refuses():
    with pytest.raises(ValueError, match="gain_routh_rows: a continuous loop"):
        gain_routh_rows(ct.tf([1], [1, 0.5], 0.01))
    with pytest.raises(ValueError, match="gain_routh_rows: the loop is improper"):
        gain_routh_rows(ct.tf([1, 0, 0], [1, 1]))
    with pytest.raises(ValueError, match="s\\^2 row's first entry is zero for every K"):
        gain_routh_rows(ct.tf([1], [1, 0, 1, 1]))


def test_the_auxiliary_polynomial_of_the_row_above_a_row_of_zeros_gives_the_crossing():
    """The lab motor's position loop at its ultimate gain: the s¹ row vanishes, and the s²
    row's auxiliary polynomial has the roots ±jω180."""
    motor = DCMotor.preset("lab_pmdc_12v")
    loop = motor.position_tf()
    ku, _, w180, _ = ct.margin(loop)
    table = routh_table(np.polyadd(loop.den[0][0], ku * np.asarray(loop.num[0][0])))
    assert table.auxiliary_rows == (2,)
    roots = np.roots(table.auxiliary_polynomial(1))
    np.testing.assert_allclose(np.sort(roots.imag), [-w180, w180], rtol=1e-6)
    np.testing.assert_allclose(table.auxiliary_polynomial(0), [1, 0, table.rows[0][1], 0])
    for bad in (-1, 4, 1.0, True):
        with pytest.raises(ValueError, match="auxiliary_polynomial: row must be an index 0…3"):
            table.auxiliary_polynomial(bad)
