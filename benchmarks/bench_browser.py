"""Slider step to redrawn plot in a real browser: labkit's dashboards, ipympl, bqplot, interact.

Both run in the same JupyterLab and headless Chromium (tools/browser.py, as the
browser test uses). Each step is one ArrowRight/ArrowLeft on the J slider's
handle; its latency runs from the key press (a keydown listener) to the new
image in the DOM (a MutationObserver: the Dashboard's ``<img>`` gets a new
``src``, interact's output gets a new ``<img>``), both stamped in the page with
``performance.now()``. labkit's side is notebook 01's MotorDashboard as a
student runs it; the peer is what a student would write instead —
``ipywidgets.interact`` with the inline backend, a new three-panel figure per
step — on the same motor, simulation and slider. The kernel-only cost of the
same two is ``bench_slider.py``. A third row, a ready PNG pushed into an Image,
is the floor any kernel-drawn plot pays for the Jupyter round trip.

Measured on the 2-core development machine while other jobs ran (load 1.2–2.9),
over seven runs: the Dashboard 55–69 ms median (68–105 ms p95), interact
278–498 ms median (429–1066 ms p95), 4.7–8.2× in labkit's favour; the floor
53–56 ms median. The browser's own part is 3–4 ms: nearly all of what remains
of a Dashboard step is Jupyter's message round trip (mostly the way back,
kernel → server → page), not labkit's simulate-and-draw.

A fourth row is notebook 01a's LoopShapingDashboard (Bode with |S| and |T|, Nyquist, the
closed-loop step and python-control's margins on every step), its kp slider: 58.5 ms median
(67.6 ms p95) in the run that added it, beside 58.8 ms for notebook 01's dashboard and a
53.6 ms floor — as fast as notebook 01's. A fifth is the same dashboard on its lecture-demo
page, served by Voilà (``make demo``): 48.9 ms median (60.7 ms p95) in the run that added it
(notebook 01's 58.6, the floor 53.7 in JupyterLab: Voilà's relay is the shorter one).

Since issue 31 notebook 01's and 01a's dashboards are drawn in the browser
(``labkit.widgets._inbrowser``): the rows "in the browser" are those, in JupyterLab and on
their Voilà demo pages, beside the same lessons drawn in the kernel (a copy whose first cell
sets ``LABKIT_DASHBOARD=kernel``) and the same three panels drawn with ipympl and with bqplot
(what a user would pick for a faster plot). A redraw is stamped when it is in the DOM (a new
image, the canvas's ``data-frame``, an SVG path bqplot moved, or ipympl's ``drawImage`` into
its canvas), then at the start of the next animation frame, the one that shows it.
Three runs on the 2-core machine, other helpers' jobs running; key → plot median / p95 (ms),
then → next frame median (ms):

=============================  ==================  ==================  ==================
row                            run 1 (load 4–7)    run 2 (load 7–7.8)  run 3 (load 3.4–3.8)
=============================  ==================  ==================  ==================
01, in the browser             4.95 / 11.7, 26.6*  2.40 / 12.6, 18.0   1.40 / 1.8, 5.9
01a (kp), in the browser       3.10 / 5.6, 12.7    4.55 / 12.0, 14.7   2.35 / 11.3, 9.8
01 demo page, in the browser   3.65 / 8.7, 17.3*   1.60 / 6.7, 15.9    1.50 / 4.3, 5.9
01a demo page, in the browser  3.90 / 10.8, 12.2   6.35 / 12.9, 26.6   2.15 / 8.9, 7.3
01, kernel-drawn               56.7 / 65.6, 65.8   143 / 169, 160      67.7 / 80.9, 75.8
01a (kp), kernel-drawn         71.3 / 102, 83.8    132 / 172, 148      56.1 / 70.2, 65.7
ipympl                         185 / 235, 191      408 / 544, 420      223 / 272, 227
bqplot                         37.4 / 64.7, 64.1   81.4 / 136, 182     37.2 / 55.6, 49.2
interact, inline               269 / 506, 285      488 / 718, 513      253 / 453, 268
floor (a ready PNG)            49.1 / 88.7, 64.0   59.6 / 79.4, 67.5   53.8 / 62.0, 63.2
=============================  ==================  ==================  ==================

(* before the widget sent the kernel its message after the frame instead of before it.) The
plot is redrawn 1.4–6.4 ms (median) after the key; the frame that shows it starts 6–10 ms
after the key at load 3.5, 15–27 ms at load 7 (a software-rastered headless page on two
overloaded cores), against 66–160 ms for the kernel path and 49–182 ms for bqplot, the fastest
peer: in run 3, 8.3× bqplot's and 12.8× the kernel path's median to the next frame.
"""

from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING

import nbformat
import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tools"))
import browser  # noqa: E402
from _timing import summary  # noqa: E402

if TYPE_CHECKING:
    from playwright.sync_api import Page

WARMUP_STEPS = 5
MEASURED_STEPS = 30  # half to the right, then back
STEP_TIMEOUT_MS = 60_000

# What a student writes without labkit: interact, inline backend, a new figure each step.
PEER_CELLS = [
    f"""\
import sys

import matplotlib.pyplot as plt
import ipywidgets as widgets
from labkit.models import DCMotor
from labkit.plots import use_style
from labkit.widgets import MotorDashboard
from labkit.widgets._dashboards import _log_slider  # the very same J slider

sys.path.insert(0, {str(ROOT / "benchmarks")!r})
from bench_slider import interact_figure  # the figure bench_slider.py times in the kernel

use_style()
pmdc = DCMotor.preset("datadriven_pmdc")
model = MotorDashboard(pmdc, mode="PI", kp=1.0, ki=10.0)  # its simulation, not displayed""",
    """\
def plot(**values):
    interact_figure(model, values)
    plt.show()


fixed = {name: widgets.fixed(value) for name, value in model.values().items() if name != "J"}
shown = widgets.interact(plot, J=_log_slider("J", pmdc.J, "kg·m²"), **fixed)
shown.widget.add_class("peer");""",
    """\
# The floor: the same slider and Image, and a PNG of the Dashboard's size already made.
from itertools import cycle

frames = cycle([model.image.value, (model.update(J=2 * pmdc.J), model.image.value)[1]])
floor_image = widgets.Image(value=model.image.value, format="png",
                            layout=widgets.Layout(width="100%"))
floor_slider = _log_slider("J", pmdc.J, "kg·m²")
floor_slider.observe(lambda _: setattr(floor_image, "value", next(frames)), names="value")
widgets.VBox([floor_slider, floor_image]).add_class("floor")""",
]

# The same three panels as notebook 01's dashboard (speed and voltage, nominal in grey, the
# closed-loop poles) with what a user would pick for a fast plot instead: ipympl (one
# figure, set_ydata + draw_idle: the kernel renders, the browser paints the PNG into a
# canvas) and bqplot (SVG drawn in the browser from arrays the kernel sends).
PEER_SETUP = """\
import sys
import ipywidgets as widgets
from labkit.models import DCMotor
from labkit.widgets import MotorDashboard
from labkit.widgets._dashboards import _log_slider  # the very same J slider

pmdc = DCMotor.preset("datadriven_pmdc")
model = MotorDashboard(pmdc, mode="PI", kp=1.0, ki=10.0)  # its simulation, not displayed
t = model.t


def simulate(J):
    motor = model.motor_for(pmdc.R, pmdc.L, J, pmdc.b, pmdc.K)
    poles = model._loop_poles(motor, "PI", 1.0, 10.0)
    return model._simulate(motor, "PI", 1.0, 10.0), poles


ref, _ = simulate(pmdc.J)
slider = _log_slider("J", pmdc.J, "kg·m²")"""

IPYMPL_CELLS = [
    "%matplotlib widget",
    PEER_SETUP,
    """\
import matplotlib.pyplot as plt
from labkit.plots import use_style

use_style()
plt.ioff()
fig, (ax_y, ax_u, ax_p) = plt.subplots(1, 3, figsize=(12, 3.6),
                                       gridspec_kw={"width_ratios": [2.2, 1.4, 1.2]})
resp, poles = simulate(pmdc.J)
ax_y.plot(t, ref.y, color="0.7", lw=2.5, label="nominal motor")
(line_y,) = ax_y.plot(t, resp.y, label="with sliders")
ax_u.plot(t, ref.u, color="0.7", lw=2.5)
(line_u,) = ax_u.plot(t, resp.u)
points = ax_p.scatter(poles.real, poles.imag, marker="x")
ax_y.set(xlabel="time t (s)", ylabel="speed ω (rad/s)")
ax_u.set(xlabel="time t (s)", ylabel="voltage u (V)")


def moved(change):
    resp, poles = simulate(change.new)
    line_y.set_ydata(resp.y)
    line_u.set_ydata(resp.u)
    points.set_offsets(list(zip(poles.real, poles.imag)))
    for ax in (ax_y, ax_u):
        ax.relim()
        ax.autoscale_view()
    fig.canvas.draw_idle()


slider.observe(moved, names="value")
widgets.VBox([slider, fig.canvas]).add_class("peer-ipympl")""",
]

BQPLOT_CELLS = [
    PEER_SETUP,
    """\
import bqplot as bq

resp, poles = simulate(pmdc.J)


def panel(ys, x_label, y_label, colors, marks=()):
    sx, sy = bq.LinearScale(), bq.LinearScale()
    line = bq.Lines(x=t, y=ys, scales={"x": sx, "y": sy}, colors=colors)
    axes = [bq.Axis(scale=sx, label=x_label), bq.Axis(scale=sy, label=y_label,
                                                       orientation="vertical")]
    return line, bq.Figure(marks=[line, *marks], axes=axes, animation_duration=0,
                           layout=widgets.Layout(width="33%", height="360px"))


line_y, fig_y = panel([ref.y, resp.y], "time t (s)", "speed ω (rad/s)", ["#b3b3b3", "#1f77b4"])
line_u, fig_u = panel([ref.u, resp.u], "time t (s)", "voltage u (V)", ["#b3b3b3", "#1f77b4"])
px, py = bq.LinearScale(), bq.LinearScale()
points = bq.Scatter(x=poles.real, y=poles.imag, scales={"x": px, "y": py}, marker="cross")
fig_p = bq.Figure(marks=[points], axes=[bq.Axis(scale=px, label="real (1/s)"),
                                        bq.Axis(scale=py, orientation="vertical")],
                  animation_duration=0, layout=widgets.Layout(width="33%", height="360px"))


def moved(change):
    resp, poles = simulate(change.new)
    line_y.y = [ref.y, resp.y]
    line_u.y = [ref.u, resp.u]
    points.x, points.y = poles.real, poles.imag


slider.observe(moved, names="value")
widgets.VBox([slider, widgets.HBox([fig_y, fig_u, fig_p])]).add_class("peer-bqplot")""",
]

# Stamps the key press and the first redraw under ``root`` after it (performance.now(), ms):
# a new image (labkit's kernel path, interact), a canvas the in-browser dashboard redrew
# (its data-frame attribute), an SVG path bqplot moved, or a PNG ipympl painted into its
# canvas (drawImage, wrapped by CANVAS_PROBE); and the start of the next animation frame
# after it, the frame that shows the new plot.
INSTALL_PROBE = """root => {
    window.__probe = {pressed: null, shown: null, frame: null};
    document.addEventListener('keydown', () => {
        window.__probe = {pressed: performance.now(), shown: null, frame: null};
    }, true);
    window.__redrawn = () => {
        const p = window.__probe;
        if (p.pressed === null || p.shown !== null) return;
        p.shown = performance.now();
        requestAnimationFrame(() => { p.frame = performance.now(); });
    };
    new MutationObserver(records => {
        if (records.some(r =>
            (r.type === 'attributes' && ['IMG', 'CANVAS', 'path'].includes(r.target.tagName))
            || [...r.addedNodes].some(n => n.tagName === 'IMG'
                                          || (n.querySelector && n.querySelector('img')))))
            window.__redrawn();
    }).observe(root, {subtree: true, childList: true, attributes: true,
                      attributeFilter: ['src', 'data-frame', 'd']});
}"""

# ipympl paints each PNG the kernel sends into its canvas: no DOM change to observe.
CANVAS_PROBE = """(() => {
    const draw = CanvasRenderingContext2D.prototype.drawImage;
    CanvasRenderingContext2D.prototype.drawImage = function (...args) {
        const out = draw.apply(this, args);
        if (window.__redrawn && this.canvas.closest && this.canvas.closest('.peer-ipympl'))
            window.__redrawn();
        return out;
    };
})();"""


# Stamps every websocket message the page sends or receives (performance.now(), ms), to
# split a step into the browser's part and the server's + kernel's. Runs before the page's
# own scripts, so JupyterLab's kernel connection is one of these sockets.
WEBSOCKET_PROBE = """(() => {
    window.__frames = {sent: [], received: []};
    const Native = window.WebSocket;
    const send = Native.prototype.send;
    Native.prototype.send = function (data) {
        window.__frames.sent.push(performance.now());
        return send.call(this, data);
    };
    function Stamped(...args) {
        const socket = new Native(...args);
        socket.addEventListener('message', () => window.__frames.received.push(performance.now()));
        return socket;
    }
    Stamped.prototype = Native.prototype;
    for (const state of ['CONNECTING', 'OPEN', 'CLOSING', 'CLOSED']) Stamped[state] = Native[state];
    window.WebSocket = Stamped;
})();"""

# [total, browser, server + kernel, to the next frame] of the step just shown, in ms. A
# plot drawn before any message left (in the browser) has no kernel part: NaN.
SPLIT_STEP = """() => {
    const {pressed, shown, frame} = window.__probe;
    const sent = window.__frames.sent.find(t => t >= pressed);
    const last = window.__frames.received.filter(t => t <= shown).pop();
    if (sent === undefined || sent > shown || last === undefined || last < sent)
        return [shown - pressed, shown - pressed, NaN, frame - pressed];
    return [shown - pressed, (sent - pressed) + (shown - last), last - sent, frame - pressed];
}"""


def peer_notebook(folder: Path, cells: list[str] = PEER_CELLS, name: str = "interact") -> Path:
    """Write a peer notebook of ``cells`` into ``folder``; return its path."""
    nb = nbformat.v4.new_notebook()
    nb.cells = [nbformat.v4.new_code_cell(code) for code in cells]
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3",
                                 "language": "python"}
    path = folder / f"peer_{name}.ipynb"
    nbformat.write(nb, path)
    return path


def _slider_handle(root, slider: str):
    """The key target of the slider labelled ``slider…``: an ipywidgets slider's handle, or
    the in-browser dashboard's range input."""
    ranges = root.locator(f"input[type=range][aria-label^='{slider}']")
    if ranges.count():
        return ranges.first
    return root.locator(".widget-slider").filter(has_text=slider).locator(".noUi-handle")


def step_latencies(page: Page, root_selector: str, slider: str = "J (", *,
                   settle=browser.wait_for_idle_kernel) -> np.ndarray:
    """Per measured step of the slider labelled ``slider`` under ``root_selector``: seconds
    (total, browser, server+kernel, frame).

    total runs from the key press to the redrawn plot (a new image in the DOM, a redrawn
    canvas, a moved SVG path); browser is the key press to the first websocket message sent
    plus the last message received to the redraw (all of it for a plot drawn in the
    browser, whose server+kernel part is NaN); server+kernel is what lies between
    (Jupyter's relay, the kernel's compute and its replies); frame runs to the start of
    the next animation frame after the redraw, the one that shows it.
    """
    root = page.locator(root_selector).first
    root.scroll_into_view_if_needed()
    root.evaluate(INSTALL_PROBE)
    handle = _slider_handle(root, slider)
    keys = ["ArrowRight"] * WARMUP_STEPS + (["ArrowRight"] * (MEASURED_STEPS // 2)
                                            + ["ArrowLeft"] * (MEASURED_STEPS // 2))
    rows = []
    for key in keys:
        page.evaluate("() => { window.__frames = {sent: [], received: []}; }")
        handle.press(key)
        page.wait_for_function("() => window.__probe.frame !== null",
                               timeout=STEP_TIMEOUT_MS, polling="raf")
        rows.append(page.evaluate(SPLIT_STEP))
        settle(page)  # one step at a time, as a careful student moves
    return np.array(rows[WARMUP_STEPS:]) / 1e3


def _lesson(page: Page, lab: browser.Lab, source: Path, selector: str, slider: str):
    browser.open_notebook(page, lab, lab.add_notebook(source))
    browser.run_all_cells(page)
    steps = step_latencies(page, selector, slider)
    lab.shut_down_kernels()  # each notebook gets the cores to itself
    return steps


def measure(work: Path) -> dict[str, np.ndarray]:
    """Run every notebook in one JupyterLab and browser, then the demo pages; latencies."""
    out = {}
    with browser.lab_session(work) as lab, browser.chromium_page(work) as page:
        page.add_init_script(WEBSOCKET_PROBE)
        page.add_init_script(CANVAS_PROBE)
        nb01, nb01a = "01_first_principles.ipynb", "01a_frequency_response.ipynb"
        out["01 MotorDashboard, in the browser"] = _lesson(
            page, lab, browser.NOTEBOOKS / nb01, ".labkit-dashboard", "J (")
        out["01 MotorDashboard, kernel-drawn"] = _lesson(
            page, lab, browser.kernel_drawn_copy(nb01, work), ".labkit-dashboard", "J (")
        out["01a LoopShapingDashboard (kp), in the browser"] = _lesson(
            page, lab, browser.NOTEBOOKS / nb01a, ".labkit-dashboard", "kp (")
        out["01a LoopShapingDashboard (kp), kernel-drawn"] = _lesson(
            page, lab, browser.kernel_drawn_copy(nb01a, work), ".labkit-dashboard", "kp (")
        out["ipympl: one figure, set_ydata + draw_idle"] = _lesson(
            page, lab, peer_notebook(work, IPYMPL_CELLS, "ipympl"), ".peer-ipympl", "J (")
        out["bqplot: Lines and Scatter, new arrays"] = _lesson(
            page, lab, peer_notebook(work, BQPLOT_CELLS, "bqplot"), ".peer-bqplot", "J (")
        browser.open_notebook(page, lab, lab.add_notebook(peer_notebook(work)))
        browser.run_all_cells(page)
        out["ipywidgets.interact, inline backend"] = step_latencies(page, ".peer", "J (")
        out["floor: a ready PNG into an Image"] = step_latencies(page, ".floor", "J (")
        lab.shut_down_kernels()
    with browser.voila_session(work) as url, browser.chromium_page(work) as page:
        page.add_init_script(WEBSOCKET_PROBE)
        for page_name, slider, row in (("01_motor.ipynb", "J (", "01 motor demo page (Voilà)"),
                                       ("05_loop_shaping.ipynb", "kp (",
                                        "01a loop-shaping demo page (Voilà)")):
            page.goto(f"{url}/voila/render/{page_name}", wait_until="domcontentloaded")
            page.locator(".labkit-dashboard").wait_for(timeout=STEP_TIMEOUT_MS)
            # a Voilà page has no execution indicator: let the kernel write the status line
            out[row + ", in the browser"] = step_latencies(
                page, ".labkit-dashboard", slider, settle=lambda p: p.wait_for_timeout(400))
    return out


def main() -> int:
    print(__doc__.splitlines()[0])
    missing = browser.missing_browser_parts()
    if missing:
        if os.environ.get("LABKIT_SKIP_BROWSER") == "1":
            print(f"  skipped (LABKIT_SKIP_BROWSER=1): needs {missing}")
            return 0
        print(f"  needs {missing} (or LABKIT_SKIP_BROWSER=1 to skip)")
        return 1
    with tempfile.TemporaryDirectory(prefix="labkit-bench-browser-") as tmp:
        results = measure(Path(tmp))
    print(f"  J slider (kp for 01a), {MEASURED_STEPS} steps after {WARMUP_STEPS} warm-up, "
          f"load average {os.getloadavg()[0]:.1f} at the end ({os.cpu_count()} cores)")
    print("  key press → redrawn plot (new image, redrawn canvas, moved SVG path), then to the "
          "next animation frame; medians of the split:")
    print(f"  {'':46s} {'key → plot':>35s}   {'→ frame':>8s} {'browser':>8s} {'kernel':>8s}")
    for name, seconds in results.items():
        frame = np.median(seconds[:, 3]) * 1e3
        browser_ms = np.median(seconds[:, 1]) * 1e3
        kernel = seconds[:, 2]
        server = f"{np.nanmedian(kernel) * 1e3:5.1f} ms" if np.isfinite(kernel).any() else "   none"
        print(f"  {name:46s} {summary(seconds[:, 0])}   {frame:5.1f} ms {browser_ms:5.1f} ms "
              f"{server}")

    def ratio(slow: str, fast: str) -> str:
        a, b = results[slow], results[fast]
        return (f"{np.median(a[:, 0]) / np.median(b[:, 0]):5.1f}× (median), "
                f"{np.percentile(a[:, 0], 95) / np.percentile(b[:, 0], 95):5.1f}× (p95); "
                f"to the next frame {np.median(a[:, 3]) / np.median(b[:, 3]):4.1f}× (median)")

    ours = "01 MotorDashboard, in the browser"
    for other in ("01 MotorDashboard, kernel-drawn", "ipympl: one figure, set_ydata + draw_idle",
                  "bqplot: Lines and Scatter, new arrays", "ipywidgets.interact, inline backend",
                  "floor: a ready PNG into an Image"):
        print(f"  in-browser 01 is {ratio(other, ours)} faster than {other}")
    shaping = ratio("01a LoopShapingDashboard (kp), kernel-drawn",
                    "01a LoopShapingDashboard (kp), in the browser")
    print(f"  in-browser 01a is {shaping} faster than kernel-drawn 01a")
    in_browser = {name: np.median(seconds[:, 0]) * 1e3 for name, seconds in results.items()
                  if "in the browser" in name}
    slowest = max(in_browser, key=in_browser.get)
    print(f"  goal (issue 31: ≤ {FRAME_MS:g} ms median key press → redrawn plot, notebooks 01 and "
          f"01a and their demo pages): slowest {slowest}, {in_browser[slowest]:.1f} ms — "
          f"{'holds' if in_browser[slowest] <= FRAME_MS else 'MISSED'}")
    return 0


FRAME_MS = 16.0   # one frame at 60 Hz


if __name__ == "__main__":
    sys.exit(main())
