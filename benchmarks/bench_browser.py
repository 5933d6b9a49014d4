"""Slider step to redrawn plot in a real browser: labkit's Dashboard against ipywidgets.interact.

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

# Stamps the key press and the next new image under ``root`` (performance.now(), ms).
INSTALL_PROBE = """root => {
    window.__probe = {pressed: null, shown: null};
    document.addEventListener('keydown', () => {
        window.__probe.pressed = performance.now(); window.__probe.shown = null;
    }, true);
    new MutationObserver(records => {
        const p = window.__probe;
        if (p.pressed === null || p.shown !== null) return;
        const newImage = records.some(r =>
            (r.type === 'attributes' && r.target.tagName === 'IMG')
            || [...r.addedNodes].some(n => n.tagName === 'IMG'
                                          || (n.querySelector && n.querySelector('img'))));
        if (newImage) p.shown = performance.now();
    }).observe(root, {subtree: true, childList: true, attributes: true,
                      attributeFilter: ['src']});
}"""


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

# [total, browser, server + kernel] of the step just shown, in ms.
SPLIT_STEP = """() => {
    const {pressed, shown} = window.__probe;
    const sent = window.__frames.sent.find(t => t >= pressed) ?? pressed;
    const last = window.__frames.received.filter(t => t <= shown).pop() ?? shown;
    return [shown - pressed, (sent - pressed) + (shown - last), last - sent];
}"""


def peer_notebook(folder: Path) -> Path:
    """Write the interact notebook into ``folder``; return its path."""
    nb = nbformat.v4.new_notebook()
    nb.cells = [nbformat.v4.new_code_cell(code) for code in PEER_CELLS]
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3",
                                 "language": "python"}
    path = folder / "peer_interact.ipynb"
    nbformat.write(nb, path)
    return path


def step_latencies(page: Page, root_selector: str, slider: str = "J (", *,
                   settle=browser.wait_for_idle_kernel) -> np.ndarray:
    """Per measured step of the slider labelled ``slider`` under ``root_selector``: seconds
    (total, browser, server+kernel).

    total runs from the key press to the new image in the DOM; browser is the
    key press to the first websocket message sent plus the last message
    received to the new image; server+kernel is what lies between (Jupyter's
    relay, the kernel's compute and its replies).
    """
    root = page.locator(root_selector)
    root.scroll_into_view_if_needed()
    root.evaluate(INSTALL_PROBE)
    handle = root.locator(".widget-slider").filter(has_text=slider).locator(".noUi-handle")
    keys = ["ArrowRight"] * WARMUP_STEPS + (["ArrowRight"] * (MEASURED_STEPS // 2)
                                            + ["ArrowLeft"] * (MEASURED_STEPS // 2))
    rows = []
    for key in keys:
        page.evaluate("() => { window.__frames = {sent: [], received: []}; }")
        handle.press(key)
        page.wait_for_function("() => window.__probe.shown !== null",
                               timeout=STEP_TIMEOUT_MS, polling="raf")
        rows.append(page.evaluate(SPLIT_STEP))
        settle(page)  # one step at a time, as a careful student moves
    return np.array(rows[WARMUP_STEPS:]) / 1e3


def measure(work: Path) -> dict[str, np.ndarray]:
    """Run both notebooks in one JupyterLab and browser; latencies per UI."""
    with browser.lab_session(work) as lab, browser.chromium_page(work) as page:
        page.add_init_script(WEBSOCKET_PROBE)
        browser.open_notebook(page, lab, lab.add_notebook(
            browser.NOTEBOOKS / "01_first_principles.ipynb"))
        browser.run_all_cells(page)
        ours = step_latencies(page, ".labkit-dashboard")
        lab.shut_down_kernels()  # each notebook gets the cores to itself
        browser.open_notebook(page, lab, lab.add_notebook(
            browser.NOTEBOOKS / "01a_frequency_response.ipynb"))
        browser.run_all_cells(page)
        shaping = step_latencies(page, ".labkit-dashboard", slider="kp (")
        lab.shut_down_kernels()
        browser.open_notebook(page, lab, lab.add_notebook(peer_notebook(work)))
        browser.run_all_cells(page)
        peer = step_latencies(page, ".peer")
        floor = step_latencies(page, ".floor")
        lab.shut_down_kernels()
    with browser.voila_session(work) as url, browser.chromium_page(work) as page:
        page.add_init_script(WEBSOCKET_PROBE)
        page.goto(f"{url}/voila/render/05_loop_shaping.ipynb", wait_until="domcontentloaded")
        page.locator(".labkit-dashboard").wait_for(timeout=STEP_TIMEOUT_MS)
        # a Voilà page has no execution indicator: let the kernel finish the step's redraw
        demo = step_latencies(page, ".labkit-dashboard", slider="kp (",
                              settle=lambda p: p.wait_for_timeout(400))
    return {"labkit MotorDashboard (notebook 01)": ours,
            "ipywidgets.interact, inline backend": peer,
            "floor: a ready PNG into an Image": floor,
            "labkit LoopShapingDashboard (01a, kp)": shaping,
            "the same, lecture demo page (Voilà)": demo}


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
          "key press → new image in the DOM (medians of the split on the right):")
    print(f"  {'':40s} {'key → image':>35s}   {'browser':>8s} {'server+kernel':>14s}")
    for name, seconds in results.items():
        browser_ms, server_ms = np.median(seconds[:, 1:], axis=0) * 1e3
        print(f"  {name:40s} {summary(seconds[:, 0])}   {browser_ms:5.1f} ms {server_ms:8.1f} ms")
    ours, peer = (seconds[:, 0] for seconds in list(results.values())[:2])
    print(f"  labkit is {np.median(peer) / np.median(ours):4.1f}× faster (median), "
          f"{np.percentile(peer, 95) / np.percentile(ours, 95):4.1f}× (p95)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
