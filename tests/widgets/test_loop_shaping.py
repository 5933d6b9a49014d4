"""The frequency-domain dashboards of notebooks 01a and 01b: what they draw, that it is
python-control's, and that a blitted frame is a full redraw."""

from __future__ import annotations

import io

import control as ct
import numpy as np
import pytest
from PIL import Image

from labkit.analysis.locus import closed_loop_poles
from labkit.controllers import PID
from labkit.models import DCMotor
from labkit.rig.virtual import VirtualRig
from labkit.widgets import LoopShapingDashboard, RootLocusDashboard
from labkit.widgets._loop_shaping import controller_tf, feedback_step

MOTOR = DCMotor.preset("lab_pmdc_12v").linear()


def _pixels(png: bytes) -> np.ndarray:
    return np.asarray(Image.open(io.BytesIO(png))).astype(int)


@pytest.fixture(scope="module")
def shaping():
    return LoopShapingDashboard(VirtualRig().continuous_model(), kind="PI", kp=0.02, ki=1.0)


def test_the_margins_shown_are_python_controls(shaping):
    shaping.update(kind="PI", kp=0.03, ki=2.0)
    loop = PID(0.03, 2.0).tf() * VirtualRig().continuous_model()
    assert np.allclose(shaping.margins, ct.margin(loop))
    assert "PM" in shaping.status.value and "GM" in shaping.status.value
    # the Bode line is |L(jω)| of that loop
    np.testing.assert_allclose(shaping.l_mag.get_ydata(),
                               20 * np.log10(np.abs(loop(1j * shaping.omega))), rtol=1e-9)


def test_every_controller_kind_draws_and_a_p_gain_past_ku_is_unstable(shaping):
    for kind in ("P", "PID", "lead-lag", "PI"):
        shaping.update(kind=kind)
        assert shaping.status.value
    ku = ct.margin(VirtualRig().continuous_model())[0]
    shaping.update(kind="P", kp=1.5 * ku)
    assert "unstable" in shaping.status.value.lower()
    assert shaping.warning.get_text() == "UNSTABLE closed loop"
    shaping.update(kind="P", kp=0.5 * ku)
    assert shaping.warning.get_text() == ""


def test_blitted_frames_match_a_full_redraw(shaping):
    shaping.update(kind="PI", kp=0.025, ki=1.5)
    blitted = _pixels(shaping.render())
    shaping._background = None                      # force a full draw of the same state
    full = _pixels(shaping.render())
    assert np.mean(np.abs(blitted - full)) < 0.5


def test_the_step_is_the_closed_loops():
    g = MOTOR.speed_tf()
    c = controller_tf("PI", kp=0.02, ki=1.0)
    t = np.linspace(0, 0.3, 601)
    num, den = (np.atleast_1d(np.squeeze(p)) for p in ((c * g).num[0][0], (c * g).den[0][0]))
    y, stable = feedback_step(num, den, t)
    reference = ct.step_response(ct.feedback(c * g, 1), t).outputs
    assert stable and np.max(np.abs(y - np.squeeze(reference))) < 1e-6
    y, stable = feedback_step(num * -5, den, t)       # positive feedback: diverges
    assert not stable and np.isnan(y[-1])
    with pytest.raises(ValueError, match="kind"):
        controller_tf("PIDD")


@pytest.fixture(scope="module")
def locus():
    return RootLocusDashboard({"speed": MOTOR.speed_tf(), "position": MOTOR.position_tf()},
                              gain=0.1, gain_range=(1e-3, 1e3),
                              views={"position": (-300, 50, 500)})


def test_the_gain_slider_moves_the_poles_to_the_roots_of_d_plus_kn(locus):
    locus.update(loop="position", K=10.0)
    x, y = locus.now.get_data()
    expected = closed_loop_poles(MOTOR.position_tf(), 10.0)
    assert np.allclose(np.sort_complex(np.asarray(x) + 1j * np.asarray(y)),
                       np.sort_complex(expected))
    assert locus.ax_rl.get_xlim() == (-300, 50)
    locus.update(K=100.0)                             # past the crossing at K = 60.3
    assert "unstable" in locus.status.value.lower()
    locus.update(loop="speed", K=1.0)
    assert "pair" in locus.status.value and "ζ" in locus.status.value


def test_a_root_locus_dashboard_needs_a_loop():
    with pytest.raises(ValueError, match="at least one loop"):
        RootLocusDashboard({})
