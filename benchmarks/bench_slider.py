"""One slider step of notebook 01's motor dashboard: simulate + redraw, in the kernel.

labkit's :class:`~labkit.widgets.MotorDashboard` keeps one figure, blits the
moving lines and sends a PNG to an ``ipywidgets.Image``. The peer is what a
notebook usually does — ``ipywidgets.interact`` with the inline backend, which
builds a new figure each step and renders it with ``bbox_inches="tight"`` —
doing the same simulation and the same three panels. Both are timed in the
same run over the same slider moves (small steps of every slider, as a drag
produces, plus mode switches that force a full redraw).

What the browser adds on top (Jupyter's message round trip and the image
decode) is measured key press to new image in ``bench_browser.py``.
Aim: under 50 ms per step in the kernel.
"""

from __future__ import annotations

import io
import time

import matplotlib
import matplotlib.pyplot as plt
import numpy as np

from labkit.models import DCMotor
from labkit.plots import pole_map, use_style
from labkit.widgets import MotorDashboard


def slider_moves(d: MotorDashboard, steps: int = 12) -> list[dict]:
    """Small moves of each slider (what a drag sends), then the mode buttons."""
    moves = []
    for name in ("R", "L", "J", "b", "K", "kp", "ki"):
        c = d.controls[name]
        for k in range(steps):
            moves.append({name: c.value * 10 ** (0.02 * (k + 1))})
        moves.append({name: c.value})
    moves += [{"mode": "P"}, {"mode": "open loop"}, {"mode": "PI"}]
    return moves


def interact_figure(d: MotorDashboard, values: dict):
    """The usual inline redraw: simulate, then a new pyplot figure with the three panels.

    ``bench_browser.py`` runs this same function under ``ipywidgets.interact``.
    """
    motor = d.motor_for(values["R"], values["L"], values["J"], values["b"], values["K"])
    resp = d._simulate(motor, values["mode"], values["kp"], values["ki"])
    ref = d._simulate(d.nominal, values["mode"], values["kp"], values["ki"])
    fig, (ax_y, ax_u, ax_p) = plt.subplots(1, 3, figsize=(12, 3.6),
                                            gridspec_kw={"width_ratios": [2.2, 1.4, 1.2]})
    ax_y.plot(d.t, ref.y, color="0.7", lw=2.5, label="nominal motor")
    ax_y.plot(d.t, resp.y, label="with sliders")
    ax_u.plot(d.t, ref.u, color="0.7", lw=2.5)
    ax_u.plot(d.t, resp.u)
    pole_map(ax_p, d._loop_poles(motor, values["mode"], values["kp"], values["ki"]))
    ax_y.set(xlabel="time t (s)", ylabel="speed ω (rad/s)")
    ax_y.legend()
    return fig


def interact_style(d: MotorDashboard, values: dict) -> None:
    """:func:`interact_figure` rendered as the inline backend does: a tight PNG."""
    fig = interact_figure(d, values)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", bbox_inches="tight")
    plt.close(fig)


def main() -> None:
    matplotlib.use("Agg")  # here, not at import: bench_browser.py imports this in a notebook
    use_style()
    print(__doc__.splitlines()[0])
    for preset, kp, ki in (("datadriven_pmdc", 1.0, 10.0), ("separately_excited", 2.182, 35.81)):
        d = MotorDashboard(DCMotor.preset(preset), kp=kp, ki=ki)
        moves = slider_moves(d)
        for m in moves[:5]:
            d.update(**m)  # warm up
        before = d.full_redraws
        ours = np.array([d.update(**m) for m in moves])
        full = d.full_redraws - before
        peer = []
        for m in moves:
            values = d.values() | m
            start = time.perf_counter()
            interact_style(d, values)
            peer.append(time.perf_counter() - start)
        peer = np.array(peer)
        print(f"{preset}: {len(moves)} slider steps, {full} of them rescaled an axis "
              f"(that axes' ticks and labels repainted); the rest only blit the curves")
        for name, secs in (("labkit MotorDashboard.update", ours),
                           ("interact-style new figure + tight PNG", peer)):
            print(f"  {name:40s} {np.median(secs) * 1e3:7.1f} ms median, "
                  f"{np.percentile(secs, 95) * 1e3:7.1f} ms p95, "
                  f"{secs.max() * 1e3:7.1f} ms max")
        print(f"  labkit is {np.median(peer) / np.median(ours):5.1f}× faster (median); "
              f"aim under 50 ms: median {'met' if np.median(ours) < 0.05 else 'NOT met'}, "
              f"p95 {'met' if np.percentile(ours, 95) < 0.05 else 'NOT met'}")


if __name__ == "__main__":
    main()
