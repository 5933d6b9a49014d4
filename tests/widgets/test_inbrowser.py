"""The in-browser dashboards: the numbers the browser draws are the kernel's.

The ES module the browser runs (``labkit/widgets/_inbrowser.mjs``) is run here in node on the
model the kernel sends (``browser_spec()``), and its curves are compared with what the
kernel-drawn dashboard computes for the same slider values. Skipped where node is missing.
"""

from __future__ import annotations

import json
import shutil
import subprocess
from types import SimpleNamespace
from unittest.mock import Mock

import numpy as np
import pytest

from labkit.models import DCMotor
from labkit.rig.virtual import VirtualRig
from labkit.widgets import LoopShapingDashboard, MotorDashboard, _inbrowser
from labkit.widgets._inbrowser import MODULE, why_kernel_drawn

NODE = shutil.which("node")
needs_node = pytest.mark.skipif(NODE is None, reason="needs node (apt-get install nodejs)")

# Reads {spec, cases} on stdin; prints what motorLoop / loopShape give for each case.
DRIVER = """
import { motorLoop, loopShape } from %s;
let text = "";
process.stdin.on("data", (d) => { text += d; });
process.stdin.on("end", () => {
  const { spec, cases } = JSON.parse(text);
  const plain = (a) => Array.from(a, (v) => (Number.isFinite(v) ? v : null));
  const out = cases.map((v) => {
    if (spec.kind === "motor") {
      const motor = { R: v.R, L: v.L, J: v.J, b: v.b, K: v.K, Kb: v.K };
      const r = motorLoop(motor, v.mode, v.kp, v.ki, spec.t);
      return { y: plain(r.y), u: plain(r.u), poles: r.loopPoles, stable: r.stable,
               message: r.message };
    }
    const s = loopShape(spec, v.kind, v);
    return { dbL: plain(s.dbL), dbS: plain(s.dbS), dbT: plain(s.dbT), phase: plain(s.phase),
             step: plain(s.step), stable: s.stable, ms: s.ms };
  });
  process.stdout.write(JSON.stringify(out));
});
"""


def _in_node(spec: dict, cases: list[dict], tmp_path) -> list[dict]:
    driver = tmp_path / "driver.mjs"
    driver.write_text(DRIVER % json.dumps(MODULE.as_uri()))
    done = subprocess.run([NODE, str(driver)], input=json.dumps({"spec": spec, "cases": cases}),
                          capture_output=True, text=True, timeout=120, check=True)
    return json.loads(done.stdout)


def _array(values) -> np.ndarray:
    return np.array([np.nan if v is None else v for v in values], float)


@needs_node
def test_the_motor_the_browser_draws_is_the_kernels(tmp_path):
    dash = MotorDashboard(DCMotor.preset("datadriven_pmdc"), kp=1.0, ki=10.0)
    base = dash.values()
    cases = [dict(base), dict(base, J=0.03, kp=4.0, ki=40.0), dict(base, mode="P", R=2.5, L=0.02),
             dict(base, mode="open loop", b=0.05, K=0.5), dict(base, kp=0.011, ki=900.0)]
    browser = _in_node(dash.browser_spec(), cases, tmp_path)
    for case, got in zip(cases, browser, strict=True):
        dash.update(**case)
        kernel = dash._simulate(dash.motor_for(case["R"], case["L"], case["J"], case["b"],
                                               case["K"]), case["mode"], case["kp"], case["ki"])
        assert got["stable"] == kernel.stable, case
        if not kernel.stable:   # the same warning; the curves stop where each says diverged
            assert dash.warning.get_text() == "UNSTABLE: " + got["message"]
            continue
        scale = np.abs(kernel.y).max()
        np.testing.assert_allclose(_array(got["y"]), kernel.y, rtol=0, atol=1e-9 * scale)
        np.testing.assert_allclose(_array(got["u"]), kernel.u, rtol=0,
                                   atol=1e-9 * np.abs(kernel.u).max())
        poles = np.array([complex(*p) for p in got["poles"]])
        expected = dash._loop_poles(dash.motor_for(case["R"], case["L"], case["J"], case["b"],
                                                   case["K"]), case["mode"], case["kp"],
                                    case["ki"])
        # each kernel pole has a browser pole next to it (the order of a pair may differ)
        gap = np.abs(poles[:, None] - expected[None, :]).min(axis=0)
        assert poles.size == expected.size and np.all(gap < 1e-8 * np.abs(expected)), case


@needs_node
def test_the_loop_the_browser_draws_is_the_kernels(tmp_path):
    dash = LoopShapingDashboard(VirtualRig().continuous_model(), kind="PI", kp=0.02, ki=1.0,
                                kd=2e-5, N=2000.0, K=0.02, wz=50.0, wp=500.0)
    base = dash.values()
    cases = [dict(base), dict(base, kind="P", kp=0.05), dict(base, kind="PID", kd=1e-4),
             dict(base, kind="lead-lag", K=0.05, wz=30.0, wp=300.0),
             dict(base, kind="P", kp=2.0)]   # unstable
    browser = _in_node(dash.browser_spec(), cases, tmp_path)
    for case, got in zip(cases, browser, strict=True):
        dash.update(**case)
        for key, line in (("dbL", dash.l_mag), ("dbS", dash.s_mag), ("dbT", dash.t_mag),
                          ("phase", dash.l_ph)):
            np.testing.assert_allclose(_array(got[key]), line.get_ydata(), rtol=0, atol=1e-7,
                                       err_msg=f"{key} for {case}")
        kernel_step = dash.step.get_ydata()
        assert got["stable"] == ("UNSTABLE" not in dash.warning.get_text()), case
        finite = np.isfinite(kernel_step)
        np.testing.assert_array_equal(np.isfinite(_array(got["step"])), finite)
        # The kernel steps the 8th-order loop as a polynomial filter (lfilter of zoh_filter's
        # b, a), the browser as a state recursion: both exact ZOH, rounding apart by ~5e-7 of
        # the step — a thousandth of a pixel; 1e-5 still catches any wrong model or grid.
        np.testing.assert_allclose(_array(got["step"])[finite], kernel_step[finite], rtol=0,
                                   atol=1e-5 * max(1.0, np.abs(kernel_step[finite]).max()),
                                   err_msg=f"step for {case}")
        assert f"Ms {got['ms']:.2f}" in dash.status.value


def test_the_kernel_path_is_chosen_by_the_variable(monkeypatch):
    monkeypatch.setenv("LABKIT_DASHBOARD", "kernel")
    assert why_kernel_drawn() == "LABKIT_DASHBOARD=kernel"
    monkeypatch.delenv("LABKIT_DASHBOARD")
    assert why_kernel_drawn() is None   # anywidget is in environment.txt


def test_without_anywidget_the_dashboard_is_kernel_drawn_and_says_so(monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "anywidget", None)   # import anywidget → ImportError
    reason = why_kernel_drawn()
    assert reason is not None and "anywidget" in reason
    shown = []
    monkeypatch.setattr("labkit.widgets._dashboards.display", shown.append)
    dash = MotorDashboard(DCMotor.preset("datadriven_pmdc"))
    dash._ipython_display_()
    (box,) = shown
    assert "Drawn in the kernel" in box.children[0].value and "anywidget" in box.children[0].value
    assert box.children[1] is dash.widget


def test_with_anywidget_the_browser_widget_keeps_the_kernels_controls_and_text(monkeypatch):
    shown = []
    monkeypatch.setattr("labkit.widgets._dashboards.display", shown.append)
    dash = MotorDashboard(DCMotor.preset("datadriven_pmdc"))
    dash._ipython_display_()
    ((widget,),) = (box.children for box in shown)   # in its box (with_fallback)
    assert widget.spec["kind"] == "motor" and len(widget.spec["controls"]) == 8
    old = widget.status
    widget.values = dict(widget.values, J=0.02)      # what a slider move in the browser sends
    assert dash.controls["J"].value == 0.02
    assert widget.status != old and widget.status == dash.status.value and "rise" in old


def test_a_control_moved_in_the_kernel_is_sent_to_the_browser(monkeypatch):
    shown = []
    monkeypatch.setattr("labkit.widgets._dashboards.display", shown.append)
    dash = LoopShapingDashboard(VirtualRig().continuous_model())
    dash._ipython_display_()
    ((widget,),) = (box.children for box in shown)
    dash.update(kp=0.05, kind="PID")      # a cell (or a button) moves the controls
    assert widget.values["kp"] == 0.05 and widget.values["kind"] == "PID"
    assert widget.status == dash.status.value


@needs_node
def test_the_crossover_lines_are_where_the_kernels_margins_are(tmp_path):
    dash = LoopShapingDashboard(VirtualRig().continuous_model(), kind="PI", kp=0.02, ki=1.0,
                                omega=np.logspace(0, 4.3, 500))
    driver = tmp_path / "crossings.mjs"
    driver.write_text(f"""
import {{ loopShape }} from {json.dumps(MODULE.as_uri())};
import fs from "fs";
const spec = JSON.parse(fs.readFileSync(0, "utf8"));
const s = loopShape(spec, "PI", {{ kp: 0.02, ki: 1.0 }});
process.stdout.write(JSON.stringify([s.wGain, s.wPhase]));
""")
    done = subprocess.run([NODE, str(driver)], input=json.dumps(dash.browser_spec()),
                          capture_output=True, text=True, timeout=120, check=True)
    w_gain, w_phase = json.loads(done.stdout)
    gm, pm, w_pc, w_gc = dash.margins
    # the browser reads them off the 500-point grid (0.9 % apart): within a grid step
    assert w_gain == pytest.approx(w_gc, rel=0.01)
    assert w_phase == pytest.approx(w_pc, rel=0.01)


# ---- the fallback: the kernel draws the dashboard when the page does not -------------------

class Timers:
    """Stands in for the kernel's event loop: what ``_call_later`` was asked to run."""

    def __init__(self):
        self.pending = []

    def call_later(self, delay, callback):
        handle = Mock()
        self.pending.append((delay, callback, handle))
        return handle

    def run(self):
        """Run what is due and not cancelled (as the loop would, on time)."""
        due, self.pending = self.pending, []
        for _delay, callback, handle in due:
            if not handle.cancel.called:
                callback()


@pytest.fixture
def shown_box(monkeypatch):
    """A motor dashboard displayed with anywidget (its box, widget, dashboard and timers)."""
    timers = Timers()
    monkeypatch.setattr(_inbrowser, "_call_later", timers.call_later)
    shown = []
    monkeypatch.setattr("labkit.widgets._dashboards.display", shown.append)
    dash = MotorDashboard(DCMotor.preset("datadriven_pmdc"))
    dash._ipython_display_()
    (box,) = shown
    (widget,) = box.children
    return box, widget, dash, timers


def _browser_says(widget, content):
    widget._handle_custom_msg(content, [])   # what the page's model.send(content) arrives as


def test_where_no_front_end_shows_the_box_nothing_is_scheduled(shown_box):
    box, widget, _dash, timers = shown_box   # nbval, plain Python: no view, no timer
    assert box._view_count == 0 and timers.pending == [] and box.children == (widget,)


def test_a_page_that_draws_the_widget_keeps_it(shown_box):
    box, widget, _dash, timers = shown_box
    box._view_count = 1                       # the front-end showed the box
    ((delay, _, _),) = timers.pending
    assert delay == _inbrowser.DRAWN_WITHIN_S
    _browser_says(widget, {"labkit": "drawn"})
    timers.run()
    assert box.children == (widget,)
    box._view_count = 2                       # shown again (a reload): no new wait
    assert timers.pending == []


def test_a_page_that_never_draws_it_gets_the_kernel_drawn_dashboard(shown_box):
    box, widget, dash, timers = shown_box
    box._view_count = 1
    timers.run()                              # DRAWN_WITHIN_S later, nothing heard
    note, kernel = box.children
    assert kernel is dash.widget and dash.image.value
    assert "Drawn in the kernel (the in-browser plot did not load within 3 s)" in note.value
    dash.controls["J"].value = 0.02           # the kernel-drawn sliders work
    assert "rise" in dash.status.value
    _browser_says(widget, {"labkit": "drawn"})   # too late: stays kernel-drawn
    assert box.children[1] is dash.widget


def test_an_error_in_the_page_falls_back_at_once(shown_box):
    box, widget, dash, timers = shown_box
    box._view_count = 1
    _browser_says(widget, {"labkit": "failed", "message": "TypeError: <ctx> is null"})
    note, kernel = box.children
    assert kernel is dash.widget
    assert "the in-browser plot failed: TypeError: &lt;ctx&gt; is null" in note.value
    assert all(handle.cancel.called for _, _, handle in timers.pending)


def test_a_wait_that_ends_late_waits_once_more_for_queued_messages(shown_box, monkeypatch):
    box, widget, _dash, timers = shown_box
    box._view_count = 1
    ((_, waited, _),) = timers.pending
    timers.pending.clear()
    later = _inbrowser.time.monotonic() + _inbrowser.DRAWN_WITHIN_S + 5   # a 5 s cell ran
    monkeypatch.setattr(_inbrowser, "time", SimpleNamespace(monotonic=lambda: later))
    waited()
    ((delay, _, _),) = timers.pending
    assert delay == _inbrowser.LATE_S and box.children == (widget,)
    _browser_says(widget, {"labkit": "drawn"})   # it was queued behind the cell
    timers.run()
    assert box.children == (widget,)


def test_without_an_event_loop_no_timer_is_made():
    assert _inbrowser._call_later(0.0, lambda: None) is None


def test_a_kernel_with_no_front_end_never_falls_back(tmp_path):
    # nbval, nbclient, a book build: a real kernel, but no page shows the box, so no wait is
    # started and nothing arrives later (the wait is shortened: were one started, it would end
    # during the sleep). The display is the one output; the box still holds the widget.
    import nbformat
    from nbclient import NotebookClient

    cells = ["import asyncio\n"
             "import labkit.widgets._dashboards as dashboards, labkit.widgets._inbrowser as ib\n"
             "from labkit.models import DCMotor\nfrom labkit.widgets import MotorDashboard\n"
             "ib.DRAWN_WITHIN_S, shown, show = 0.05, [], dashboards.display\n"
             "dashboards.display = lambda box: (shown.append(box), show(box))",
             "MotorDashboard(DCMotor.preset('datadriven_pmdc'))",
             "await asyncio.sleep(1.0)",
             "(box,) = shown\nprint(box._view_count, [type(c).__name__ for c in box.children])"]
    nb = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell(c) for c in cells])
    NotebookClient(nb, timeout=120, kernel_name="python3",
                   resources={"metadata": {"path": str(tmp_path)}}).execute()
    outputs = [cell.outputs for cell in nb.cells]
    assert [len(o) for o in outputs] == [0, 1, 0, 1], outputs
    assert "application/vnd.jupyter.widget-view+json" in outputs[1][0]["data"]
    assert outputs[3][0]["text"] == "0 ['InBrowserDashboard']\n"


def test_an_error_in_a_later_redraw_falls_back_too(shown_box):
    """The page drew the plot, then a slider move threw: the kernel takes over all the same."""
    box, widget, dash, timers = shown_box
    box._view_count = 1
    _browser_says(widget, {"labkit": "drawn"})
    timers.run()
    assert box.children == (widget,)
    _browser_says(widget, {"labkit": "failed", "message": "RangeError: bad scale"})
    note, kernel = box.children
    assert kernel is dash.widget and "the in-browser plot failed: RangeError" in note.value
