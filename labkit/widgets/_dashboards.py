"""Slider dashboards for the notebooks.

Why not ``ipywidgets.interact`` with the inline backend? It builds a new figure
and a tight-bbox PNG on every slider step (about 120 ms in the kernel on a
2-core machine), which a student sees as lag. A :class:`Dashboard` keeps one
figure, moves only the line data, and sends the PNG to an ``ipywidgets.Image``:
the whole simulate-and-redraw stays well under 50 ms (``benchmarks/``).
"""

from __future__ import annotations

import io
import math
import time
from abc import ABC, abstractmethod
from dataclasses import replace

import ipywidgets as w
import numpy as np
import PIL.Image
from IPython.display import display
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.patches import Rectangle
from matplotlib.transforms import Bbox

from .._base import validate as check
from ..controllers import PID
from ..errors import MetricsError
from ..models import DCMotor
from ..plots import UNSTABLE_COLOR, figure, pole_map
from ..sim import Response, closed_loop, open_loop
from ._inbrowser import browser_widget, kernel_note, motor_spec, why_kernel_drawn, with_fallback
from ._static import FramedBox, frame_count, with_frames

__all__ = ["Dashboard", "MotorDashboard", "ResponseDashboard", "LivePlot"]


class Dashboard(ABC):
    """One reusable figure redrawn from a set of controls.

    Subclasses build ``self.fig``, the controls and the artists that move
    (passed as ``animated``), then implement :meth:`redraw`, which receives the
    current control values as keyword arguments and updates those artists.
    Rendering blits: the static part of the figure (axes, ticks, labels) is
    drawn once and only the moving artists are drawn on each step. When data
    leaves the axes, :meth:`fit` widens the limits and the next render redraws
    that axes' ticks and labels, not the whole figure. :meth:`update` returns
    the seconds one step took, so benchmarks measure exactly what a slider
    step costs.

    Parameters
    ----------
    controls : dict of name → ipywidgets.ValueWidget
        The controls, by the keyword :meth:`redraw` receives each one's value as.
    fig : matplotlib.figure.Figure
        The figure, built by the subclass.
    animated : iterable of matplotlib artists
        The artists :meth:`redraw` moves (drawn on each step; the rest once).
    footer : str
        HTML shown under the figure (e.g. what to look for).
    """

    dpi = 72

    def __init__(self, controls: dict[str, w.ValueWidget], fig, animated, *,
                 footer: str = "") -> None:
        self.controls = controls
        self.fig = fig
        self.animated = list(animated)
        for artist in self.animated:
            artist.set_animated(True)
        self.image = w.Image(format="png", layout=w.Layout(width="100%"))
        self.status = w.HTML()
        self.footer = footer
        self._static = None  # a book build's display of the frames (see _ipython_display_)
        self._setting = False
        self._canvas: FigureCanvasAgg | None = None
        self._background = None
        self._stale_axes: set = set()
        self._boxes: dict = {}
        self.full_redraws = 0  # renders that redrew ticks and labels (after a rescale)
        for c in controls.values():
            c.observe(self._on_change, names="value")
        self.widget = w.VBox([w.HBox(list(controls.values()),
                                     layout=w.Layout(flex_flow="row wrap")),
                              self.image, self.status, w.HTML(footer)])
        # Stable hooks for the browser test and benchmark (tests/system/test_browser.py).
        self.widget.add_class("labkit-dashboard")
        self.status.add_class("labkit-status")

    def values(self) -> dict:
        """Current value of every control.

        Returns
        -------
        dict
            Control name → its widget's ``value``.
        """
        return {name: c.value for name, c in self.controls.items()}

    def update(self, **changes) -> float:
        """Set controls, redraw once, and return the seconds it took (simulate + render).

        Parameters
        ----------
        **changes
            New values by control name; setting them does not trigger extra redraws.

        Returns
        -------
        float
            Wall-clock time of the whole step (s).

        Raises
        ------
        KeyError
            If a name is not one of the controls.
        """
        start = time.perf_counter()
        self._setting = True
        try:
            for name, value in changes.items():
                self.controls[name].value = value
        finally:
            self._setting = False
        self.redraw(**self.values())
        self.image.value = self.render()
        return time.perf_counter() - start

    def fit(self, ax, axis: str, lo: float, hi: float, *, fill: float = 0.3,
            headroom: float = 0.25) -> None:
        """Keep ``lo..hi`` in view on ``ax``'s x or y axis, rescaling only when needed.

        Limits change only when the data leaves the view or fills less than
        ``fill`` of it, and then leave ``headroom`` (a fraction of the data's
        span) on each side, so a slider drag rescales rarely: a rescale redraws
        that axes' ticks and labels on the next render, a normal step only the
        moving artists.

        Parameters
        ----------
        ax : matplotlib.axes.Axes
            An axes of this dashboard's figure.
        axis : {"x", "y"}
            Which axis to keep the data in.
        lo, hi : float
            Data range to keep in view (data units); if either is not finite, nothing changes.
        fill : float
            Smallest fraction of the view the data may fill before the view shrinks.
        headroom : float
            Margin left beyond ``lo`` and ``hi`` on a rescale, as a fraction of ``hi - lo``
            (a side at or across zero gets 5 % instead).
        """
        if not (np.isfinite(lo) and np.isfinite(hi)):
            return
        get, set_ = (ax.get_ylim, ax.set_ylim) if axis == "y" else (ax.get_xlim, ax.set_xlim)
        cur_lo, cur_hi = get()
        span = max(hi - lo, 1e-12 * max(1.0, abs(hi)))
        inside = cur_lo <= lo and hi <= cur_hi
        if inside and span >= fill * (cur_hi - cur_lo):
            return
        # Pad only the sides where the data does not sit on zero (keeps 0 as an edge).
        pad = headroom * span
        set_(lo - (pad if lo < 0 else 0.05 * span), hi + (pad if hi > 0 else 0.05 * span))
        self.restyle(ax)

    def restyle(self, ax) -> None:
        """Mark ``ax``'s static part (limits, ticks, labels, title) as changed.

        The next render redraws that axes only, not the whole figure.

        Parameters
        ----------
        ax : matplotlib.axes.Axes
            An axes of this dashboard's figure.
        """
        self._stale_axes.add(ax)

    def render(self) -> bytes:
        """The figure as PNG bytes (blitted when the static part is unchanged).

        Returns
        -------
        bytes
            A PNG image of the figure at :attr:`dpi` dots per inch.
        """
        if self._canvas is None:
            self.fig.set_dpi(self.dpi)
            self._canvas = FigureCanvasAgg(self.fig)
            # Lay the figure out once, then freeze it: constrained layout on every
            # redraw would double the cost of a slider step.
            self._canvas.draw()
            self.fig.set_layout_engine("none")
        canvas = self._canvas
        renderer = canvas.get_renderer()
        if self._background is None:
            canvas.draw()  # animated artists are left out of this
            self._background = canvas.copy_from_bbox(self.fig.bbox)
            self._stale_axes.clear()
            self._boxes = {ax: ax.get_tightbbox(renderer) for ax in self.fig.axes}
        else:
            canvas.restore_region(self._background)
        if self._stale_axes:
            # Repaint only the axes whose ticks or labels changed: blank the area its
            # old and new tick labels and title cover, draw it, keep that as background.
            self.full_redraws += 1
            new = {ax: ax.get_tightbbox(renderer) for ax in self.fig.axes}
            blanks = [Bbox.union([self._boxes[ax], new[ax]]).padded(2) for ax in self._stale_axes]
            # A blanked area can reach into a neighbour (a long "UNSTABLE …" warning makes
            # an axes' tight box wide): that neighbour is redrawn too, and so is any axes
            # its own box overlaps once it is blanked, until no more are touched.
            redraw = set(self._stale_axes)
            while True:
                touched = {ax for ax in self.fig.axes if ax not in redraw
                           and any(new[ax].overlaps(b) for b in blanks)}
                if not touched:
                    break
                redraw |= touched
                blanks += [Bbox.union([self._boxes[ax], new[ax]]).padded(2) for ax in touched]
            for box in blanks:
                blank = Rectangle((box.x0, box.y0), box.width, box.height, transform=None,
                                  facecolor=self.fig.get_facecolor(), edgecolor="none")
                blank.set_figure(self.fig)
                blank.draw(renderer)
            for ax in self.fig.axes:  # in the figure's order, so overlaps stack as before
                if ax in redraw:
                    ax.draw(renderer)
                    self._boxes[ax] = new[ax]
            self._stale_axes.clear()
            self._background = canvas.copy_from_bbox(self.fig.bbox)
        for artist in self.animated:
            if artist.get_visible():
                artist.axes.draw_artist(artist)
        rgba = np.asarray(canvas.buffer_rgba())
        buf = io.BytesIO()
        PIL.Image.fromarray(rgba).save(buf, format="png", compress_level=1)
        return buf.getvalue()

    @abstractmethod
    def redraw(self, **values) -> None:
        """Move the artists for these control values (each dashboard says how).

        Parameters
        ----------
        **values
            The current value of every control, by name (as :meth:`values` gives them).
        """

    def _on_change(self, _change) -> None:
        if not self._setting:
            self.update()

    def panel(self, *above: w.Widget) -> w.VBox:
        """The dashboard's widget under ``above`` (a button that drives a control, say).

        Display the box instead of the dashboard: in a book build it carries the
        dashboard's frames as the dashboard itself does (``labkit.widgets._static``).

        Parameters
        ----------
        *above : ipywidgets.Widget
            Widgets shown above the dashboard.

        Returns
        -------
        ipywidgets.VBox
            ``above`` and :attr:`widget`, in one box.
        """
        return FramedBox([*above, self.widget], self)

    def browser_spec(self) -> dict | None:
        """The model the browser needs to draw this dashboard itself; None if it cannot.

        A dashboard whose loop the browser can evaluate (``labkit.widgets._inbrowser``)
        returns the data it sends once; the others are drawn in the kernel.

        Returns
        -------
        dict or None
        """
        return None

    def _ipython_display_(self) -> None:
        if not self.image.value:
            self.update()
        if frame_count():  # a book build: the widget and its frames, for a page with no kernel
            self._static = display(with_frames(self.widget._repr_mimebundle_(), self),
                                   raw=True, display_id=True)
            return
        spec = self.browser_spec()
        reason = None if spec is None else why_kernel_drawn()
        if spec is not None and reason is None:
            # slider → plot without the kernel; the kernel draws it if the page cannot
            display(with_fallback(browser_widget(self, spec), self))
        elif spec is not None:
            display(w.VBox([w.HTML(kernel_note(reason)), self.widget]))
        else:
            display(self.widget)


def _log_slider(name: str, nominal: float, unit: str, decades: float = 1.0) -> w.FloatLogSlider:
    center = math.log10(nominal)
    return w.FloatLogSlider(value=nominal, base=10, min=center - decades, max=center + decades,
                            step=0.02, description=f"{name} ({unit})", readout_format=".3g",
                            continuous_update=True, style={"description_width": "initial"})


_MODES = ("open loop", "P", "PI")


class MotorDashboard(Dashboard):
    """Notebook 01: how R, L, J, b, K and a P/PI controller shape a motor's speed response.

    The left panel shows the speed step response (open loop: a 1 V step; P/PI:
    a unit speed-reference step) next to the nominal motor's in grey, the middle
    one the voltage, the right one the poles: the motor's (o) and, in closed
    loop, the loop's (x).

    Parameters
    ----------
    motor : DCMotor
        The nominal motor; sliders span a decade either side of each parameter.
    mode : {"open loop", "P", "PI"}
        Initial controller.
    kp, ki : float
        Initial gains: kp in V/(rad/s) (V·s/rad), ki in V/rad (the parallel form, as for
        :class:`~labkit.controllers.PID`).
    t_end : float, optional
        Simulated time (s); by default long enough for the nominal closed loop.
    n : int
        Number of time samples.
    """

    def __init__(self, motor: DCMotor, *, mode: str = "PI", kp: float = 1.0, ki: float = 10.0,
                 t_end: float | None = None, n: int = 600) -> None:
        if mode not in _MODES:
            raise ValueError(f"MotorDashboard: mode must be one of {', '.join(map(repr, _MODES))}"
                             f", got {mode!r}")
        # the gain sliders are logarithmic: no 0 on them (mode "P" is the loop without ki)
        kp, ki = (check.positive(name, value, where="MotorDashboard")
                  for name, value in (("kp", kp), ("ki", ki)))
        if t_end is not None:
            t_end = check.positive("t_end", t_end, where="MotorDashboard")
        n = check.count("n", n, 2, where="MotorDashboard")
        self.nominal = motor.linear()
        controls = {
            "R": _log_slider("R", motor.R, "Ω"),
            "L": _log_slider("L", motor.L, "H"),
            "J": _log_slider("J", motor.J, "kg·m²"),
            "b": _log_slider("b", max(motor.b, 1e-9), "N·m·s/rad"),
            "K": _log_slider("K", motor.K, "N·m/A"),
            "mode": w.ToggleButtons(options=list(_MODES), value=mode,
                                    description="control"),
            "kp": _log_slider("kp", kp, "V·s/rad", decades=2),
            "ki": _log_slider("ki", ki, "V/rad", decades=2),
        }
        if t_end is None:
            slowest = min(abs(p.real) for p in self._loop_poles(self.nominal, mode, kp, ki))
            t_end = min(8.0 / slowest, 100.0)
        self.t = np.linspace(0.0, t_end, n)
        fig, axes = figure(1, 3, figsize=(12, 3.6), width_ratios=[2.2, 1.4, 1.2])
        self.ax_y, self.ax_u, self.ax_p = axes[0]
        ref = self._simulate(self.nominal, mode, kp, ki)
        (self.nominal_y,) = self.ax_y.plot(self.t, ref.y, color="0.7", lw=2.5,
                                           label="nominal motor")
        (self.nominal_u,) = self.ax_u.plot(self.t, ref.u, color="0.7", lw=2.5)
        (self.line_y,) = self.ax_y.plot(self.t, ref.y, label="with sliders")
        (self.line_u,) = self.ax_u.plot(self.t, ref.u)
        (self.line_r,) = self.ax_y.plot(self.t, np.ones_like(self.t), "k--", lw=1,
                                        label="reference")
        self.ax_y.set_xlabel("time t (s)")
        self.ax_y.set_ylabel("speed ω (rad/s)")
        self.ax_y.set_title(" ")  # reserve the title's space in the frozen layout
        self.ax_u.set_xlabel("time t (s)")
        self.ax_u.set_ylabel("voltage u (V)")
        self.ax_y.legend(loc="lower right")
        motor_poles = self.nominal.poles()
        pole_map(self.ax_p, motor_poles, marker="o", label="nominal motor", color="0.6")
        self.motor_pts = pole_map(self.ax_p, motor_poles, marker="o", label="motor",
                                  facecolors="none", edgecolors="C0")
        self.loop_pts = pole_map(self.ax_p, motor_poles, marker="x", label="closed loop",
                                 color="C1")
        self.ax_p.legend(loc="upper center", bbox_to_anchor=(0.5, -0.22), ncol=3, fontsize="small",
                         handletextpad=0.2, columnspacing=0.8)
        self.warning = self.ax_y.text(0.02, 0.95, "", transform=self.ax_y.transAxes,
                                      color=UNSTABLE_COLOR, va="top")
        moving = [self.nominal_y, self.nominal_u, self.line_y, self.line_u, self.line_r,
                  self.motor_pts, self.loop_pts, self.warning]
        super().__init__(controls, fig, moving, footer=(
            "<i>Look for:</i> R and K move the speed the motor reaches per volt; J sets "
            "how fast it gets there; L matters only when it is large. In closed loop, "
            "kp trades steady-state error for overshoot; ki removes the error."))
        self.update()

    # -- the model ------------------------------------------------------------
    def motor_for(self, R, L, J, b, K) -> DCMotor:
        """The nominal motor with slider values (Kb follows K, as for an ideal machine).

        Parameters
        ----------
        R, L, J, b, K : float
            Armature resistance (Ω), inductance (H), inertia (kg·m²), viscous friction
            (N·m·s/rad) and torque constant (N·m/A).

        Returns
        -------
        DCMotor
            The linear nominal motor with these parameters and ``Kb = K``.
        """
        return replace(self.nominal, R=R, L=L, J=J, b=b, K=K, Kb=K)

    def _simulate(self, motor: DCMotor, mode: str, kp: float, ki: float) -> Response:
        if mode == "open loop":
            return open_loop(motor, self.t, 1.0)
        return closed_loop(motor, PID(kp, ki if mode == "PI" else 0.0), self.t)

    @staticmethod
    def _loop_poles(motor: DCMotor, mode: str, kp: float, ki: float) -> np.ndarray:
        g = motor.speed_tf()
        if mode == "open loop":
            return g.poles()
        num, den = g.num[0][0], g.den[0][0]
        if mode == "P":
            return np.roots(np.polyadd(den, kp * num))
        return np.roots(np.polyadd(np.polymul(den, [1.0, 0.0]), np.polymul([kp, ki], num)))

    # -- drawing ---------------------------------------------------------------
    def redraw(self, R, L, J, b, K, mode, kp, ki) -> None:
        """Simulate the slider motor and the nominal one; move the lines, poles and limits.

        Parameters
        ----------
        R, L, J, b, K : float
            Motor parameters from the sliders, as for :meth:`motor_for`.
        mode : {"open loop", "P", "PI"}
            The controller: none (a 1 V step), P or PI (a unit speed-reference step).
        kp, ki : float
            Gains (V·s/rad and V/rad); ``ki`` is used only in ``"PI"`` mode.
        """
        motor = self.motor_for(R, L, J, b, K)
        resp = self._simulate(motor, mode, kp, ki)
        ref = self._simulate(self.nominal, mode, kp, ki)
        closed = mode != "open loop"
        self.line_y.set_ydata(resp.y)
        self.line_u.set_ydata(resp.u)
        self.nominal_y.set_ydata(ref.y)
        self.nominal_u.set_ydata(ref.u)
        self.line_r.set_visible(closed)
        title = "closed loop: unit speed-reference step" if closed else "open loop: 1 V step"
        if self.ax_y.get_title() != title:
            self.ax_y.set_title(title)
            self.restyle(self.ax_y)
        y_all = np.concatenate([resp.y, ref.y, [1.0] if closed else []])
        self.fit(self.ax_y, "y", min(0.0, np.nanmin(y_all)), np.nanmax(y_all))
        u_all = np.concatenate([resp.u, ref.u])
        self.fit(self.ax_u, "y", min(0.0, np.nanmin(u_all)), np.nanmax(u_all))
        poles = self._loop_poles(motor, mode, kp, ki)
        self.motor_pts.set_offsets(np.c_[motor.poles().real, motor.poles().imag])
        self.loop_pts.set_offsets(np.c_[poles.real, poles.imag] if closed else np.empty((0, 2)))
        every = np.concatenate([poles, motor.poles(), self.nominal.poles()])
        self.fit(self.ax_p, "x", min(every.real.min(), 0.0), max(every.real.max(), 0.0),
                 fill=0.1)
        reach = max(np.abs(every.imag).max(), 0.1 * np.abs(every).max())
        self.fit(self.ax_p, "y", -reach, reach, fill=0.1)
        self.warning.set_text("" if resp.stable else "UNSTABLE: " + resp.message)
        self.status.value = self._summary(resp, closed, poles)

    def browser_spec(self) -> dict:
        """The grid and the nominal motor: the browser simulates the loop itself.

        Returns
        -------
        dict
            What ``labkit.widgets._inbrowser`` sends to the browser once.
        """
        return motor_spec(self)

    @staticmethod
    def _summary(resp: Response, closed: bool, poles: np.ndarray) -> str:
        if not resp.stable:
            return f"<b style='color:{UNSTABLE_COLOR}'>{resp.message}</b>"
        try:
            m = resp.metrics()
        except MetricsError as exc:
            return f"<b>{exc}</b>"
        text = (f"rise {m.rise_time * 1e3:.1f} ms · settling {m.settling_time * 1e3:.1f} ms · "
                f"overshoot {m.overshoot:.1f} % · final {m.y_final:.4g}")
        if closed:
            text += f" · steady-state error {m.steady_state_error:.3g}"
        if poles is not None:
            text += f" · slowest pole {min(abs(p.real) for p in poles):.3g} 1/s"
        return text


class ResponseDashboard(Dashboard):
    """A closed-loop response (output and control signal) redrawn from any set of controls.

    The notebook supplies the controls and a function from their values to a
    :class:`~labkit.sim.Response` (and, optionally, a line of text); the dashboard
    draws it over a faint reference response, rescales only when needed, and
    writes the step metrics or the reason the loop is unstable underneath.

    Parameters
    ----------
    controls : dict of name → ipywidgets control
        Their values are passed to ``simulate`` by name.
    simulate : callable
        ``simulate(**values) -> Response`` or ``-> (Response, str)``.
    reference : Response, optional
        Drawn in grey for comparison (e.g. the untuned loop).
    title : str
        Figure title.
    footer : str
        HTML under the figure: what to look for.

    Examples
    --------
    A P controller sampled at 10 ms on the data-driven paper's motor:

    >>> import ipywidgets
    >>> import numpy as np
    >>> motor = DCMotor.preset("datadriven_pmdc")
    >>> t = np.linspace(0.0, 2.0, 201)
    >>> kp = ipywidgets.FloatSlider(value=1, min=0, max=5)
    >>> dash = ResponseDashboard({"kp": kp}, lambda kp: closed_loop(motor, PID(kp, Ts=0.01), t))
    >>> seconds = dash.update(kp=0.5)                  # what one slider step does
    >>> dash.response.stable, round(float(dash.response.y[-1]), 2)
    (True, 0.33)
    >>> dash                                           # doctest: +SKIP

    In a notebook, the last line shows the slider, the figure and the metrics.
    """

    def __init__(self, controls: dict, simulate, *, reference: Response | None = None,
                 title: str = "", footer: str = "") -> None:
        self.simulate = simulate
        first, _ = self._run(**{k: c.value for k, c in controls.items()})
        fig, axes = figure(2, 1, figsize=(9, 4.8), sharex=True, height_ratios=[2, 1])
        self.ax_y, self.ax_u = axes[:, 0]
        t = first.t
        if reference is not None:
            self.ax_y.plot(reference.t, reference.y, color="0.75", lw=2.5,
                           label=reference.label or "reference loop")
            self.ax_u.plot(reference.t, reference.u, color="0.75", lw=2.5)
        self.reference = reference
        if first.r is not None:
            self.ax_y.plot(t, first.r, "k--", lw=1.0, label="reference r")
        (self.line_y,) = self.ax_y.plot(t, first.y, label="response")
        (self.line_u,) = self.ax_u.plot(t, first.u)
        self.ax_y.set_ylabel(first.y_label)
        self.ax_u.set_ylabel(first.u_label)
        self.ax_u.set_xlabel("time t (s)")
        self.ax_y.set_title(title or " ")
        self.ax_y.legend(loc="lower right")
        self.warning = self.ax_y.text(0.02, 0.95, "", transform=self.ax_y.transAxes,
                                      color=UNSTABLE_COLOR, va="top")
        super().__init__(controls, fig, [self.line_y, self.line_u, self.warning], footer=footer)
        self.update()

    def _run(self, **values) -> tuple[Response, str]:
        out = self.simulate(**values)
        return (out, "") if isinstance(out, Response) else (out[0], out[1])

    def redraw(self, **values) -> None:
        """Run ``simulate`` for these values; redraw the response, limits and metrics.

        Parameters
        ----------
        **values
            The control values by name, passed on to ``simulate``. The response is kept
            as ``self.response``.
        """
        resp, note = self._run(**values)
        self.response = resp
        self.line_y.set_data(resp.t, resp.y)
        self.line_u.set_data(resp.t, resp.u)
        ys = [resp.y] + ([resp.r] if resp.r is not None else [])
        us = [resp.u]
        if self.reference is not None:
            ys.append(self.reference.y)
            us.append(self.reference.u)
        y_all, u_all = np.concatenate(ys), np.concatenate(us)
        self.fit(self.ax_y, "y", min(0.0, np.nanmin(y_all)), np.nanmax(y_all))
        self.fit(self.ax_u, "y", min(0.0, np.nanmin(u_all)), max(0.0, np.nanmax(u_all)))
        self.warning.set_text("" if resp.stable else "UNSTABLE: " + resp.message)
        self.status.value = MotorDashboard._summary(resp, True, None) + (
            f" · {note}" if note else "")


class LivePlot(Dashboard):
    """A two-panel plot that fills in while a recording arrives.

    Pass it as ``live=`` to the rig's experiments (:meth:`labkit.rig.Rig.step_test` and
    friends): it is called with every sample, which only stores it (a few µs), and it
    redraws from what it has at a bounded rate — at most every ``refresh`` seconds, and
    never more than a quarter of the time (a redraw that took 80 ms waits 240 ms for the
    next). So a slow laptop draws less often instead of falling behind; and since the
    board runs the experiment on its own clock, the plot cannot change what it records.

    Parameters
    ----------
    duration : float
        Length of the recording (s): the time axis is fixed to it.
    y_label, u_label : str
        Axis labels with units.
    refresh : float
        Shortest time between redraws (s).
    """

    def __init__(self, duration: float, *, y_label: str = "speed ω (rad/s)",
                 u_label: str = "voltage u (V)", refresh: float = 0.1) -> None:
        duration = check.positive("duration", duration, where="LivePlot")
        refresh = check.positive("refresh", refresh, where="LivePlot")
        fig, axes = figure(2, 1, figsize=(9, 4.5), sharex=True, height_ratios=[2, 1])
        self.ax_y, self.ax_u = axes[:, 0]
        (self.line_r,) = self.ax_y.plot([], [], "k--", lw=1.0, label="reference r")
        (self.line_y,) = self.ax_y.plot([], [], lw=1.2, label="measured y")
        (self.line_u,) = self.ax_u.plot([], [], lw=1.0, color="C1")
        for ax in (self.ax_y, self.ax_u):
            ax.set_xlim(0.0, duration)
        self.ax_y.set(ylabel=y_label, title="recording…")
        self.ax_u.set(ylabel=u_label, xlabel="time t (s)")
        self.ax_y.legend(loc="upper left")
        self.refresh = refresh
        self._buffer = np.empty((1024, 4))
        self.count = 0
        self.draws = 0
        self._next = -math.inf
        super().__init__({}, fig, [self.line_r, self.line_y, self.line_u])

    @property
    def rows(self) -> np.ndarray:
        """The samples received so far, shape (n, 4): t, u, y, r."""
        return self._buffer[:self.count]

    def __call__(self, t: float, u: float, y: float, r: float) -> None:
        """Add one sample (s, input, output, reference); redraw if it is time to.

        Parameters
        ----------
        t : float
            The sample's time (s), from the recording's start.
        u : float
            Input (V).
        y : float
            Measured output (e.g. rad/s).
        r : float
            Reference (y's unit).
        """
        if self.count == len(self._buffer):
            self._buffer = np.concatenate([self._buffer, np.empty_like(self._buffer)])
        self._buffer[self.count] = (t, u, y, r)
        self.count += 1
        now = time.perf_counter()
        if now >= self._next:
            self.update()
            cost = time.perf_counter() - now
            self._next = time.perf_counter() + max(self.refresh, 3.0 * cost)

    def finish(self) -> None:
        """Draw every sample received (the experiment calls this at the end)."""
        self.ax_y.set_title(f"recorded {self.count} samples")
        self.restyle(self.ax_y)
        self.update()
        if self._static is not None:  # a book build: the page shows the finished plot
            self._static.update(with_frames(self.widget._repr_mimebundle_(), self), raw=True)

    def redraw(self, **_values) -> None:
        """Draw every sample received so far (nothing before the first one).

        Parameters
        ----------
        **_values
            Ignored: a live plot has no controls.
        """
        if not self.count:
            return
        self.draws += 1
        t, u, y, r = self.rows.T.copy()  # a snapshot: the buffer may grow meanwhile
        self.line_r.set_data(t, r)
        self.line_y.set_data(t, y)
        self.line_u.set_data(t, u)
        both = np.concatenate([y, r])  # nanmin/nanmax: a sample lost on the link is NaN
        if np.isnan(both).all():
            return
        self.fit(self.ax_y, "y", min(0.0, np.nanmin(both)), max(np.nanmax(both), 1e-9))
        self.fit(self.ax_u, "y", min(0.0, np.nanmin(u)), max(np.nanmax(u), 1e-9))
