"""A dashboard drawn in the browser: the sliders redraw within one frame.

A kernel-drawn :class:`~labkit.widgets.Dashboard` pays a kernel round trip per slider step
(about 50 ms on a 2-core machine, whatever the kernel computes). Notebook 01's
:class:`~labkit.widgets.MotorDashboard` and 01a's :class:`~labkit.widgets.LoopShapingDashboard`
are linear loops, so the kernel sends the model once — the nominal motor, or the plant's
polynomials and its frequency response on the Bode grid — and a small ES module
(``_inbrowser.mjs``, an anywidget) evaluates the loop and draws a canvas in the same event as
the key press. The kernel is still told every move: it keeps the dashboard's controls in step
(``dash.values()``) and writes the status line (metrics, margins: the numbers the kernel path
prints), which arrives a round trip later without holding the redraw up.

Where anywidget is not installed or ``LABKIT_DASHBOARD=kernel`` is set, the dashboard is
drawn in the kernel as before, under a one-line note that says so; a book build's frames
(``labkit.widgets._static``) are always drawn in the kernel.

The page may still fail to run the widget (a front-end without anywidget's extension, a module
that throws, a browser with no 2D canvas): :func:`with_fallback` shows it in a box that the
kernel fills with the kernel-drawn dashboard unless the browser says, within
:data:`DRAWN_WITHIN_S` of showing the box, that it drew the plot (or at once when the module
reports an error). The wait starts only when a front-end shows the box, so where none does
(nbval, plain Python) nothing is scheduled and the outputs stay as they were.
"""

from __future__ import annotations

import asyncio
import functools
import html
import os
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
from matplotlib import rcParams

from .._base.linalg import siso_polynomials

__all__: list[str] = []   # private: the dashboards use it, nothing else does

#: ``LABKIT_DASHBOARD=kernel`` draws every dashboard in the kernel (the fallback path).
MODE_VARIABLE = "LABKIT_DASHBOARD"
MODULE = Path(__file__).with_name("_inbrowser.mjs")
#: Seconds from the page showing the dashboard's box to the kernel hearing "drawn" before the
#: kernel draws it instead. The module arrives with the widget (no fetch) and the first draw
#: takes milliseconds, so a healthy page answers in well under a second even on a loaded
#: 2-core machine; past 3 s the widget is not coming, and a student has waited long enough.
DRAWN_WITHIN_S = 3.0
#: A wait that ends this much later than due means the kernel was busy meanwhile (a cell ran):
#: the browser's "drawn" may be queued behind, so the kernel waits this long once more.
LATE_S = 0.5


def why_kernel_drawn() -> str | None:
    """Why dashboards are drawn in the kernel here, or None where the browser draws them."""
    if os.environ.get(MODE_VARIABLE, "").strip().lower() == "kernel":
        return f"{MODE_VARIABLE}=kernel"
    try:
        import anywidget  # noqa: F401
    except ImportError:
        return "anywidget is not installed (pip install anywidget, as in environment.txt)"
    return None


def kernel_note(reason: str) -> str:
    """The one line shown above a kernel-drawn dashboard that could be drawn in the browser."""
    return (f"<small>Drawn in the kernel ({reason}): each slider step waits for the "
            "kernel.</small>")


def _scale() -> float:
    """How much larger than the report style the current style's type is (the demo pages'
    projector style: 16 pt against 11), so the browser's canvas scales the same way."""
    return float(rcParams["font.size"]) / 11.0


def slider_spec(name: str, control) -> dict:
    """What the browser needs to draw one of a dashboard's controls (a log slider or toggle)."""
    if hasattr(control, "options"):
        return {"name": name, "type": "toggle", "description": control.description,
                "options": list(control.options)}
    return {"name": name, "type": "log", "description": control.description,
            "min": control.min, "max": control.max, "step": control.step}


def motor_spec(dash) -> dict:
    """The model a :class:`~labkit.widgets.MotorDashboard` sends once: grid and nominal motor."""
    m = dash.nominal
    return {"kind": "motor", "t": dash.t.tolist(),
            "nominal": {"R": m.R, "L": m.L, "J": m.J, "b": m.b, "K": m.K, "Kb": m.Kb},
            "width": 1100, "height": 380, "scale": _scale()}


def loop_spec(dash) -> dict:
    """What a :class:`~labkit.widgets.LoopShapingDashboard` sends once: the plant's polynomials,
    G(jω) on the Bode grid, the step grid and the first loop's curves (drawn in grey)."""
    num, den = siso_polynomials(dash.plant)
    g = np.polyval(num, dash._jw) / np.polyval(den, dash._jw)
    start = dash.l_start
    return {"kind": "loop", "t": dash.t.tolist(), "omega": dash.omega.tolist(),
            "G_re": g.real.tolist(), "G_im": g.imag.tolist(), "num": num.tolist(),
            "den": den.tolist(), "N": dash.N,
            "start_db": (20 * np.log10(np.abs(start))).tolist(),
            "start_phase": np.degrees(np.unwrap(np.angle(start))).tolist(),
            "width": 1100, "height": 600, "scale": _scale()}


@functools.cache
def _widget_class() -> type:
    """The anywidget class, made once (anywidget imported only where a dashboard is shown)."""
    import anywidget
    import traitlets

    class InBrowserDashboard(anywidget.AnyWidget):
        _esm = MODULE
        spec = traitlets.Dict().tag(sync=True)
        values = traitlets.Dict().tag(sync=True)
        status = traitlets.Unicode("").tag(sync=True)

    return InBrowserDashboard


def browser_widget(dash, spec: dict):
    """The anywidget that draws ``dash`` in the browser, wired to its controls and status.

    Parameters
    ----------
    dash : labkit.widgets.Dashboard
        A dashboard whose :meth:`redraw` sets ``dash.status`` (the kernel's text).
    spec : dict
        The model the browser evaluates (:func:`motor_spec`, :func:`loop_spec`).

    Returns
    -------
    anywidget.AnyWidget
    """
    full = dict(spec, footer=dash.footer,
                controls=[slider_spec(n, c) for n, c in dash.controls.items()])
    widget = _widget_class()(spec=full, values=dash.values(), status=dash.status.value)

    syncing = False

    def moved(change) -> None:
        # The browser has drawn already; here the kernel catches up: its controls, then its
        # text (redraw moves the kernel figure's artists too, but nothing renders a PNG).
        nonlocal syncing
        syncing = dash._setting = True
        try:
            for name, value in change["new"].items():
                if dash.controls[name].value != value:
                    dash.controls[name].value = value
        finally:
            syncing = dash._setting = False
        dash.redraw(**dash.values())
        widget.status = dash.status.value

    def set_in_the_kernel(_change) -> None:
        # a cell moved a control (dash.update(kp=…), a button): the browser follows
        if not syncing:
            widget.values = dash.values()

    widget.observe(moved, names="values")
    for c in dash.controls.values():
        c.observe(set_in_the_kernel, names="value")
    return widget


def _call_later(delay: float, callback: Callable[[], None]):
    """Run ``callback`` after ``delay`` s on the kernel's event loop (ipykernel runs one).

    Parameters
    ----------
    delay : float
        Seconds from now.
    callback : callable
        Called with no arguments.

    Returns
    -------
    asyncio.TimerHandle or None
        None where no event loop runs (no kernel): nothing is scheduled.
    """
    try:
        loop = asyncio.get_running_loop()
    except RuntimeError:
        return None
    return loop.call_later(delay, callback)


def with_fallback(widget, dash):
    """A box showing ``widget`` that switches to ``dash``'s kernel-drawn dashboard if the page
    does not draw it.

    The wait starts when a front-end shows the box (ipywidgets counts the box's views, which
    any widget manager does, anywidget or not): if ``widget`` has not sent ``{"labkit":
    "drawn"}`` within :data:`DRAWN_WITHIN_S` s, or as soon as it sends ``{"labkit": "failed"}``
    (its first draw or a later one threw), the box holds a one-line note and ``dash.widget``
    instead, for good.

    Parameters
    ----------
    widget : anywidget.AnyWidget
        The in-browser dashboard (:func:`browser_widget`).
    dash : labkit.widgets.Dashboard
        The dashboard it draws.

    Returns
    -------
    ipywidgets.VBox
    """
    import ipywidgets as w

    box = w.VBox([widget], _view_count=0)   # 0, not None: the front-end counts views
    state = {"drawn": False, "timer": None, "due": 0.0}

    def cancel() -> None:
        if state["timer"] is not None:
            state["timer"].cancel()
            state["timer"] = None

    def fall_back(reason: str, even_if_drawn: bool = False) -> None:
        cancel()
        if (state["drawn"] and not even_if_drawn) or widget not in box.children:
            return
        dash.update()   # the kernel's picture at the current values (nothing drew it yet)
        box.children = [w.HTML(kernel_note(reason)), dash.widget]

    def wait(delay: float) -> None:
        state["due"] = time.monotonic() + delay
        state["timer"] = _call_later(delay, waited)

    def waited() -> None:
        state["timer"] = None
        if time.monotonic() - state["due"] > LATE_S:
            wait(LATE_S)    # the kernel was busy: read the messages queued meanwhile first
        else:
            fall_back(f"the in-browser plot did not load within {DRAWN_WITHIN_S:g} s")

    def heard(_widget, content, _buffers) -> None:
        if not isinstance(content, dict):
            return
        if content.get("labkit") == "drawn":
            state["drawn"] = True
            cancel()
        elif content.get("labkit") == "failed":   # in the first draw or a later one
            message = html.escape(str(content.get("message", ""))[:200])
            fall_back(f"the in-browser plot failed: {message}", even_if_drawn=True)

    def shown(change) -> None:
        if change["new"] and not state["drawn"] and state["timer"] is None \
                and widget in box.children:
            wait(DRAWN_WITHIN_S)

    widget.on_msg(heard)
    box.observe(shown, names="_view_count")
    return box
