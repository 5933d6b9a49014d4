"""The notebooks' widgets in a real JupyterLab, driven in headless Chromium.

One JupyterLab server (from this environment, all its folders in a temporary
directory) and one browser serve every test here; each notebook is a copy, run
with Run → Run All Cells as a student would. Needs Playwright (environment.txt)
and Debian's ``chromium`` (.ci/run installs both); where either is missing the
tests are skipped with what to install as the reason (``make test`` prints it in its
summary), or fail so if ``LABKIT_REQUIRE_BROWSER=1``; ``LABKIT_SKIP_BROWSER=1`` skips them
even where everything is installed.
"""

from __future__ import annotations

import os
import shutil
import sys
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING

import nbformat
import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tools"))
import browser  # noqa: E402

if TYPE_CHECKING:
    from playwright.sync_api import Locator, Page

# A long run: make test-all (and CI), not make test.
pytestmark = pytest.mark.long

SKIP_VARIABLE = "LABKIT_SKIP_BROWSER"
REQUIRE_VARIABLE = "LABKIT_REQUIRE_BROWSER"
# The widgets answer in well under a second; a loaded 2-core machine may take longer.
WIDGET_ANSWER_MS = 60_000


def _require_browser() -> None:
    """Skip, saying what to install, where a part is missing (fail if it is required)."""
    if os.environ.get(SKIP_VARIABLE) == "1":
        pytest.skip(f"{SKIP_VARIABLE}=1: browser tests skipped on request")
    missing = browser.missing_browser_parts()
    if missing and os.environ.get(REQUIRE_VARIABLE) == "1":
        pytest.fail(f"the browser test needs {missing} ({REQUIRE_VARIABLE}=1)", pytrace=False)
    if missing:
        pytest.skip(f"the browser tests need {missing}")


@pytest.fixture(scope="module")
def lab_work(tmp_path_factory):
    return tmp_path_factory.mktemp("lab")


@pytest.fixture(scope="module")
def lab(lab_work):
    _require_browser()
    with browser.lab_session(lab_work) as session:
        yield session


@pytest.fixture(scope="module")
def page(lab, tmp_path_factory):
    with browser.chromium_page(tmp_path_factory.mktemp("chromium")) as p:
        yield p


def _run_notebook(page: Page, lab: browser.Lab, source: Path) -> None:
    """Open a copy of ``source``, run all its cells, and check none raised."""
    browser.open_notebook(page, lab, lab.add_notebook(source))
    browser.run_all_cells(page)
    errors = browser.error_outputs(page)
    assert not errors, f"{source.name}: cells raised:\n" + "\n---\n".join(errors)


def _within_answer_time(wait, what_failed: str) -> str:
    """Run a Playwright wait; a timeout fails the test saying what did not happen."""
    from playwright.sync_api import TimeoutError as PlaywrightTimeout

    try:
        return wait()
    except PlaywrightTimeout:
        pytest.fail(f"{what_failed} within {WIDGET_ANSWER_MS / 1e3:.0f} s", pytrace=False)


def _wait_for_new_image(image: Locator, old_src: str, after: str) -> None:
    _within_answer_time(lambda: browser.wait_for_new_src(image, old_src, WIDGET_ANSWER_MS),
                        f"no new plot image after {after}")


def _wait_for_text_change(locator: Locator, old: str, after: str) -> str:
    """Wait until ``locator``'s text differs from ``old``; return the new text."""
    def changed() -> str:
        locator.page.wait_for_function("([el, old]) => el.textContent !== old",
                                       arg=[locator.element_handle(), old],
                                       timeout=WIDGET_ANSWER_MS)
        return locator.text_content()

    return _within_answer_time(changed, f"the text under the plot did not change after {after}")


def test_the_harness_sees_a_cell_that_raises(page, lab, tmp_path):
    # Guards the "no cell raised" checks below: they must be able to fail.
    nb = nbformat.v4.new_notebook()
    nb.cells = [nbformat.v4.new_code_cell("print('fine')"),
                nbformat.v4.new_code_cell("raise ValueError('on purpose')")]
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3",
                                 "language": "python"}
    source = tmp_path / "raises.ipynb"
    nbformat.write(nb, source)
    browser.open_notebook(page, lab, lab.add_notebook(source))
    browser.run_all_cells(page)
    errors = browser.error_outputs(page)
    assert len(errors) == 1 and "on purpose" in errors[0]


def _one_slider_step_redraws(page, lab, source: Path, label: str, words: tuple,
                             note: str = "Drawn in the kernel (LABKIT_DASHBOARD=kernel)") -> None:
    """Run ``source``, wait for its kernel-drawn dashboard under ``note``, press ArrowRight once
    on its ``label`` slider, and check that the plot, the status line (which holds every one of
    ``words``) and the readout move."""
    _run_notebook(page, lab, source)
    output = page.locator(".jp-OutputArea-output").filter(has_text=note)
    _within_answer_time(lambda: output.locator("img.widget-image").wait_for(
        timeout=WIDGET_ANSWER_MS), f"no kernel-drawn dashboard under {note!r}")
    dashboard = output.locator(".labkit-dashboard")
    assert dashboard.count() == 1
    dashboard.scroll_into_view_if_needed()
    image = dashboard.locator("img.widget-image")
    status = dashboard.locator(".labkit-status")
    slider = dashboard.locator(".widget-slider").filter(
        has=page.locator("label.widget-label", has_text=label))
    readout = slider.locator(".widget-readout")
    old_src, old_png = image.get_attribute("src"), browser.image_digest(image)
    old_status, old_readout = status.text_content(), readout.text_content()
    assert all(word in old_status for word in words), old_status

    slider.locator(".noUi-handle").press("ArrowRight")  # one step: × 10^0.02

    _wait_for_new_image(image, old_src, after=f"the {label} slider step")
    assert browser.image_digest(image) != old_png, "the slider moved but the plot did not"
    new_status = _wait_for_text_change(status, old_status, after=f"the {label} slider step")
    assert all(word in new_status for word in words) and new_status != old_status
    assert float(readout.text_content()) > float(old_readout)


def test_notebook_01_kernel_drawn_slider_redraws_the_motor_dashboard(page, lab, tmp_path):
    _one_slider_step_redraws(page, lab,
                             browser.kernel_drawn_copy("01_first_principles.ipynb", tmp_path),
                             "J (kg·m²)", ("rise", "overshoot"))


def test_notebook_01a_kernel_drawn_kp_slider_reshapes_bode_nyquist_and_margins(page, lab,
                                                                               tmp_path):
    _one_slider_step_redraws(page, lab,
                             browser.kernel_drawn_copy("01a_frequency_response.ipynb", tmp_path),
                             "kp (V·s/rad)", ("PM", "GM", "Ms"))


def test_notebook_01_whose_widget_module_fails_falls_back_to_the_kernel(page, lab, tmp_path):
    # The page cannot run the in-browser widget (its module throws on import, as a front-end
    # without anywidget's extension cannot load it): within DRAWN_WITHIN_S the kernel draws
    # the dashboard in the same output, says why, and its sliders work.
    _one_slider_step_redraws(page, lab,
                             browser.broken_widget_copy("01_first_principles.ipynb", tmp_path),
                             "J (kg·m²)", ("rise", "overshoot"),
                             note="Drawn in the kernel (the in-browser plot did not load within")
    assert page.locator(".labkit-inbrowser").count() == 0


def test_notebook_01_in_a_lab_without_anywidgets_extension_falls_back_to_the_kernel(page,
                                                                                   tmp_path):
    # A JupyterLab whose front-end lacks anywidget (the kernel has it): the widget manager
    # shows an error in the widget's place, and the kernel's fallback replaces it.
    browser.disable_lab_extension(tmp_path, "anywidget")
    with browser.lab_session(tmp_path) as other:
        _one_slider_step_redraws(page, other, browser.NOTEBOOKS / "01_first_principles.ipynb",
                                 "J (kg·m²)", ("rise", "overshoot"),
                                 note="Drawn in the kernel (the in-browser plot did not load "
                                      "within")
        config = page.evaluate("() => JSON.parse(document.getElementById("
                               "'jupyter-config-data').textContent).disabledExtensions")
        assert "anywidget" in config   # the premise: this page had no anywidget


def test_notebook_01a_without_a_2d_canvas_falls_back_to_the_kernel_at_once(page, lab,
                                                                          tmp_path):
    # A browser whose canvas gives no 2D context: the widget's render fails and says so to the
    # kernel (the note quotes its error: no timeout involved), and the kernel-drawn dashboard
    # replaces it. Its own page (the init script), and its own copy (a notebook is opened once).
    no_canvas = page.context.new_page()
    no_canvas.set_default_timeout(60_000)
    no_canvas.on("dialog", lambda dialog: dialog.accept())
    no_canvas.add_init_script("HTMLCanvasElement.prototype.getContext = () => null;")
    source = tmp_path / "01a_frequency_response_no_canvas.ipynb"
    shutil.copy(browser.NOTEBOOKS / "01a_frequency_response.ipynb", source)
    try:
        _one_slider_step_redraws(no_canvas, lab, source,
                                 "kp (V·s/rad)", ("PM", "GM", "Ms"),
                                 note="Drawn in the kernel (the in-browser plot failed: Error: "
                                      "this browser gives the canvas no 2D context)")
    finally:
        no_canvas.close()


# What the in-browser dashboard drew last: its model, slider values and curves (plain arrays).
DRAWN = """root => {
    const {spec, values, shown} = root.__labkit;
    const plain = a => Array.from(a, v => (Number.isFinite(v) ? v : null));
    return {spec, values, frame: Number(root.querySelector('canvas').dataset.frame),
            picture: root.querySelector('canvas').toDataURL(),
            shown: Object.fromEntries(Object.entries(shown).map(
                ([k, v]) => [k, (v && v.length !== undefined && typeof v[0] === 'number')
                                ? plain(v) : v]))};
}"""


def _in_browser_step(page, lab, notebook: str, label: str, words: tuple) -> tuple[dict, dict]:
    """Run ``notebook``, press ArrowRight once on its in-browser dashboard's ``label`` slider;
    check that the canvas redraws, the slider moves one step and the kernel's status line
    (holding every one of ``words``) follows. Returns what was drawn before and after."""
    _run_notebook(page, lab, browser.NOTEBOOKS / notebook)
    dashboard = page.locator(".labkit-inbrowser")
    assert dashboard.count() == 1, "the dashboard is not drawn in the browser"
    assert page.locator("img.widget-image").count() == 0   # no kernel-drawn PNG beside it
    dashboard.scroll_into_view_if_needed()
    status = dashboard.locator(".labkit-status")
    _within_answer_time(lambda: page.wait_for_function(
        "el => el.textContent.length > 0", arg=status.element_handle(),
        timeout=WIDGET_ANSWER_MS), "the kernel's status line never arrived")
    before = dashboard.evaluate(DRAWN)
    old_status = status.text_content()
    assert all(word in old_status for word in words), old_status
    name = next(c["name"] for c in before["spec"]["controls"] if c["description"] == label)

    dashboard.get_by_label(label).press("ArrowRight")   # one step: × 10^0.02

    after = dashboard.evaluate(DRAWN)   # the redraw ran in the key's own event: no waiting
    assert after["frame"] == before["frame"] + 1
    assert after["picture"] != before["picture"], "the slider moved but the plot did not"
    assert after["values"][name] == pytest.approx(before["values"][name] * 10 ** 0.02)
    new_status = _wait_for_text_change(status, old_status, after=f"the {label} slider step")
    assert all(word in new_status for word in words)
    # The kernel has read "drawn" (sent before the move): the fallback can no longer come, and
    # had it come, its swap would have arrived before this status line.
    assert dashboard.count() == 1 and page.locator("img.widget-image").count() == 0
    assert page.get_by_text("Drawn in the kernel").count() == 0
    return before, after


def _finite(values) -> np.ndarray:
    return np.array([np.nan if v is None else v for v in values], float)


def test_notebook_01_in_browser_slider_redraws_with_the_kernels_numbers(page, lab):
    from labkit.controllers import PID
    from labkit.models import DCMotor
    from labkit.sim import closed_loop

    _, after = _in_browser_step(page, lab, "01_first_principles.ipynb", "J (kg·m²)",
                                ("rise", "overshoot"))
    v = after["values"]
    assert v["mode"] == "PI"
    motor = replace(DCMotor.preset("datadriven_pmdc"), R=v["R"], L=v["L"], J=v["J"], b=v["b"],
                    K=v["K"], Kb=v["K"])   # Kb follows K, as MotorDashboard.motor_for
    kernel = closed_loop(motor, PID(v["kp"], v["ki"]), np.array(after["spec"]["t"]))
    np.testing.assert_allclose(_finite(after["shown"]["y"]), kernel.y, rtol=0, atol=1e-9)
    np.testing.assert_allclose(_finite(after["shown"]["u"]), kernel.u, rtol=0, atol=1e-8)


def test_notebook_01a_in_browser_kp_step_redraws_with_the_kernels_numbers(page, lab):
    from labkit._base.linalg import siso_polynomials
    from labkit.rig.virtual import VirtualRig
    from labkit.widgets._loop_shaping import controller_tf, feedback_step

    _, after = _in_browser_step(page, lab, "01a_frequency_response.ipynb", "kp (V·s/rad)",
                                ("PM", "GM", "Ms"))
    v, spec = after["values"], after["spec"]
    loop = controller_tf(v["kind"], kp=v["kp"], ki=v["ki"], kd=v["kd"], N=spec["N"], K=v["K"],
                         wz=v["wz"], wp=v["wp"]) * VirtualRig().continuous_model()
    num, den = siso_polynomials(loop)
    jw = 1j * np.array(spec["omega"])
    expected = 20 * np.log10(np.abs(np.polyval(num, jw) / np.polyval(den, jw)))
    np.testing.assert_allclose(_finite(after["shown"]["dbL"]), expected, rtol=0, atol=1e-7)
    step, stable = feedback_step(num, den, np.array(spec["t"]))
    assert after["shown"]["stable"] == stable
    np.testing.assert_allclose(_finite(after["shown"]["step"]), step, rtol=0, atol=1e-5)


def test_notebook_05_button_reruns_the_ga_and_redraws(page, lab):
    _run_notebook(page, lab, browser.NOTEBOOKS / "05_genetic_algorithm.ipynb")
    button = page.locator("button", has_text="run again, next seed")
    output = page.locator(".jp-OutputArea-output").filter(has=button)
    dashboard = output.locator(".labkit-dashboard")
    button.scroll_into_view_if_needed()
    image = dashboard.locator("img.widget-image")
    status = dashboard.locator(".labkit-status")
    old_src, old_png = image.get_attribute("src"), browser.image_digest(image)
    old_status = status.text_content()
    assert "seed 1:" in old_status

    button.click()

    new_status = _wait_for_text_change(status, old_status, after="the button click")
    assert "seed 2:" in new_status and "ITAE" in new_status
    _wait_for_new_image(image, old_src, after="the button click")
    assert browser.image_digest(image) != old_png, "the GA re-ran but the plot did not change"
    assert dashboard.locator("input").input_value() == "2"


def test_the_students_terminal_shows_no_eavesdropping_warning(lab, lab_work):
    """After the notebooks above ran: the kernels' channels are encrypted (make's
    deploy/jupyter/jupyter_server_config.json), so ipykernel does not print "running over
    TCP without encryption … susceptible to eavesdropping" at each kernel start."""
    log = (lab_work / "jupyterlab.log").read_text()
    assert "Kernel started" in log
    assert "without encryption" not in log, log[-3000:]
