# %% [markdown]
# # 01e — State space on the motor: pole placement, observers, LQR
#
# **After this notebook you can**
# - write the lab motor's speed and position as $\dot x = A x + B u$, $y = C x$ from its
#   equations, and check the model against a recorded step;
# - test controllability and observability, and say what an unobservable state is;
# - place the closed loop's poles with state feedback, add integral action, and compute the
#   reference gain $\bar N$ of CTMS;
# - estimate the states with a Luenberger observer and use the separation principle;
# - design an LQR from Bryson's rule and trade speed against voltage with $Q$ and $R$;
# - design the same loop at the rig's sample time, and compare the robustness (margins at
#   the plant input) of a loop on measured states with one on an observer's estimate.
#
# **It assumes** notebook 01 (the motor's equations), 01b (poles and the root locus) and 01c
# (the sampled loop).
#
# **Data source.** The lab's 12 V motor (`DCMotor.preset("lab_pmdc_12v")`, the rig's); its step
# comes from `SOURCE` (`"recorded"`, `"virtual"`, a port or a folder; `LABKIT_SOURCE`
# overrides it). Every design below is python-control's (`control.place`, `acker`, `lqr`,
# `dlqr`); `labkit.analysis.state_space` adds the integrator, $\bar N$ and the loops, and each
# number is checked against python-control in the cell that prints it.

# %%
import numpy as np
import control as ct
import ipywidgets as w

from labkit.sources import source
from labkit.models import DCMotor
from labkit.metrics import step_metrics
from labkit.sim import Response
from labkit.analysis.state_space import (bryson, lqr_design, observer_closed_loop,
                                         observer_gain, place_poles, plant_input_loop,
                                         rank_test, state_feedback_loop)
from labkit.plots import use_style, response_figure
from labkit.course.tables import show
from labkit.widgets import ResponseDashboard

use_style()
SOURCE = "recorded"
lab = source(SOURCE)
motor = DCMotor.preset("lab_pmdc_12v")
TS = 1e-3                                       # the rig's sample time (s)

# %% [markdown]
# ## 1. The motor in state space
#
# With the armature current $i$ and the speed $\omega$ as states, the motor's two equations
# (notebook 01) are already a state-space model:
#
# $$\frac{d}{dt}\begin{bmatrix} i \\ \omega \end{bmatrix} =
# \begin{bmatrix} -R/L & -K_b/L \\ K/J & -b/J \end{bmatrix}
# \begin{bmatrix} i \\ \omega \end{bmatrix} + \begin{bmatrix} 1/L \\ 0 \end{bmatrix} v,
# \qquad y = \begin{bmatrix} 0 & 1 \end{bmatrix} \begin{bmatrix} i \\ \omega \end{bmatrix}$$
#
# and adding $\dot\theta = \omega$ gives the position model. The eigenvalues of $A$ are the
# poles of the transfer function of notebook 01.

# %%
# NBVAL_CHECK_OUTPUT
speed, position = motor.ss(), motor.ss("position")
print("A =", np.array2string(speed.A, precision=4))
print("B =", speed.B.ravel(), " C =", speed.C.ravel())
eig = np.sort(np.linalg.eigvals(speed.A).real)
tf_poles = np.sort(ct.poles(motor.speed_tf()).real)
assert np.allclose(eig, tf_poles, rtol=1e-9)
print(f"eigenvalues of A: {eig[0]:.0f} and {eig[1]:.2f} rad/s = the speed transfer "
      "function's poles")
print(f"position model: {position.nstates} states, poles "
      f"{', '.join(f'{p:.1f}' for p in np.sort(ct.poles(position).real))} rad/s")

# %% [markdown]
# The fast pole is set mostly by the armature's electrical time constant $L/R$, the slow one by
# the mechanics. Does the linear model describe the motor on the rig? The same voltage step, run
# through the model from rest, against the recorded speed:

# %%
step = lab.step()
model_y = ct.forced_response(speed, step.t - step.t[0], step.u).outputs
measured = Response(step.t, None, step.y, step.u, label="measured", y_label="ω (rad/s)",
                    u_label="v (V)")
linear = Response(step.t, None, model_y, step.u, label="linear state-space model",
                  y_label="ω (rad/s)", u_label="v (V)")
response_figure([measured, linear], title="The lab motor's step: the rig against the model")

# %%
# NBVAL_CHECK_OUTPUT
final = slice(int(0.8 * step.t.size), None)
gap = (np.mean(model_y[final]) - np.mean(step.y[final])) / np.mean(step.y[final]) * 100
print(f"steady speed: measured {np.mean(step.y[final]):.0f} rad/s, linear model "
      f"{np.mean(model_y[final]):.0f} rad/s ({gap:+.0f} %)")

# %% [markdown]
# The linear model runs faster than the rig because it has neither the bridge's 1 V dead zone
# nor the brushes' Coulomb friction (notebook 02 fits them). State feedback is designed on the
# linear model; the integral action of section 3 is what makes the loop track anyway.
#
# ## 2. Controllability and observability
#
# Pole placement needs every state to be reachable from the input (rank of
# $[B, AB, \dots]$ equal to $n$), an observer needs every state to show in the output (rank of
# $[C; CA; \dots]$). Measuring only the speed of the *position* model leaves $\theta$ unseen:
# no speed record tells where the shaft started.

# %%
# NBVAL_CHECK_OUTPUT
rows = {}
for name, plant in [("speed model, y = ω", speed), ("position model, y = θ", position),
                    ("position model, y = ω", ct.ss(position.A, position.B, [[0, 1, 0]], 0))]:
    test = rank_test(plant)
    assert test.controllable_rank == np.linalg.matrix_rank(ct.ctrb(plant.A, plant.B))
    rows[name] = {"states": test.n, "rank ctrb": test.controllable_rank,
                  "rank obsv": test.observable_rank, "controllable": test.controllable,
                  "observable": test.observable}
show(rows)

# %% [markdown]
# ## 3. Pole placement, with integral action
#
# A specification: the speed settles (2 %) within about 0.1 s without overshoot to speak of.
# Poles at $-40 \pm 30j$ rad/s give $\zeta = 0.8$ and $4/\zeta\omega_n = 0.1$ s. The law
# $u = \bar N r - K x$ puts the closed loop's poles there; $\bar N$ (CTMS's `Nbar`) scales the
# reference so the model tracks it. A third pole at $-60$ rad/s goes to an integrator of the
# error, $u = -K x + k_i \int (r - y)\,dt$, which tracks without relying on the model.

# %%
# NBVAL_CHECK_OUTPUT
poles = [-40 + 30j, -40 - 30j]
law = place_poles(speed, poles)
assert np.allclose(law.K, ct.place(speed.A, speed.B, poles).ravel(), rtol=1e-6)
assert np.allclose(law.K, ct.acker(speed.A, speed.B, poles).ravel(), rtol=1e-6)
with_integral = place_poles(speed, poles + [-60], integral=True)
print(f"K = [{law.K[0]:.3f} V/A, {law.K[1]:.4f} V/(rad/s)], N̄ = {law.nbar:.5f} "
      "(the same K from control.place and control.acker)")
print(f"with integral action: K = [{with_integral.K[0]:.3f}, {with_integral.K[1]:.4f}], "
      f"ki = {with_integral.ki:.4f} V/rad")
for name, design in [("N̄", law), ("integral", with_integral)]:
    closed = state_feedback_loop(speed, design)
    assert np.allclose(np.sort_complex(closed.poles()),
                       np.sort_complex(poles + ([-60] if design.integral else [])), rtol=1e-6)
    print(f"{name}: closed-loop poles {np.round(np.sort_complex(closed.poles()), 1)}, "
          f"DC gain {np.ravel(ct.dcgain(closed))[0]:.4f}")

# %% [markdown]
# Both track the model. Now the motor carries a viscous load the design did not know about
# (20 times the bearing friction):

# %%
# NBVAL_CHECK_OUTPUT
loaded = DCMotor.preset("lab_pmdc_12v", b=20 * motor.b).ss()
t = np.arange(0, 0.3, 1e-4)
R_STEP = 200.0                                  # rad/s: the lab's working speed
runs, table = [], {}
for name, design in [("N̄ only", law), ("integral action", with_integral)]:
    out = ct.step_response(state_feedback_loop(loaded, design) * R_STEP, t)
    y, u = np.asarray(out.outputs[:, 0])        # the loop's outputs: ω and v
    runs.append(Response(t, np.full_like(t, R_STEP), y, u, label=name, y_label="ω (rad/s)",
                         u_label="v (V)"))
    m = step_metrics(t, y, r=R_STEP)
    table[name] = {"final (rad/s)": round(float(y[-1]), 1),
                   "error (%)": round(100 * (R_STEP - y[-1]) / R_STEP, 1),
                   "settling (ms)": round(1e3 * m.settling_time), "peak v (V)": round(u.max(), 1)}
show(table)

# %%
response_figure(runs, title="State feedback on a loaded motor: N̄ alone and with integral action")

# %% [markdown]
# $\bar N$ is only as good as the model: with the load the speed falls short by the error in
# the table. The integrator removes it, at the cost of one more pole.
#
# ## 4. An observer, and the separation principle
#
# The rig measures the speed, not the current. A Luenberger observer
# $\dot{\hat x} = A\hat x + B u + L(y - C\hat x)$ estimates both, with the eigenvalues of
# $A - LC$ where we put them: faster than the loop's (a rule of thumb is 2 to 6 times), and
# here just faster than the electrical pole, at −3000 and −3500 rad/s; faster still would only
# amplify the tachometer's noise. By the separation principle the loop on $\hat x$ has the
# state-feedback poles *and* the observer's.

# %%
# NBVAL_CHECK_OUTPUT
L = observer_gain(speed, [-3000, -3500])
assert np.allclose(np.sort(np.linalg.eigvals(speed.A - L[:, None] @ speed.C).real),
                   [-3500, -3000], rtol=1e-8)
assert np.allclose(L, ct.place(speed.A.T, speed.C.T, [-3000, -3500]).ravel(), rtol=1e-6)
closed = observer_closed_loop(speed, with_integral, L)
found = np.sort_complex(closed.poles())
expected = np.sort_complex([-40 + 30j, -40 - 30j, -60, -3000, -3500])
assert np.allclose(found, expected, rtol=1e-6)
print(f"L = [{L[0]:.1f} A/(rad/s), {L[1]:.1f} 1/s]")
print("closed-loop poles on the estimate:", np.round(found, 1))

# %% [markdown]
# ## 5. LQR, from Bryson's rule
#
# Instead of choosing poles, the linear-quadratic regulator minimises
# $\int (x^\top Q x + u^\top R u)\,dt$. Bryson's rule starts from the largest acceptable value
# of each state and of the input: $Q_{ii} = 1/x_{i,\max}^2$, $R = 1/u_{\max}^2$. Here 2 A,
# 200 rad/s of speed error, 20 rad of integrated error, and the 12 V supply. The slider
# multiplies $R$ by $\rho$: cheaper voltage (small $\rho$) buys speed, until the supply
# limits it.

# %%
# NBVAL_CHECK_OUTPUT
Q, R = bryson([2.0, 200.0, 20.0], 12.0)
lqr_law = lqr_design(speed, Q, R, integral=True)
aa = np.block([[speed.A, np.zeros((2, 1))], [-speed.C, np.zeros((1, 1))]])
ba = np.vstack([speed.B, [[0.0]]])
k_ct = ct.lqr(aa, ba, Q, R)[0].ravel()
assert np.allclose(np.r_[lqr_law.K, -lqr_law.ki], k_ct, rtol=1e-8)
out = ct.step_response(state_feedback_loop(speed, lqr_law) * R_STEP, t)
y, u = np.asarray(out.outputs[:, 0])
m = step_metrics(t, y, r=R_STEP)
print(f"Bryson's LQR: K = [{lqr_law.K[0]:.3f}, {lqr_law.K[1]:.4f}], ki = {lqr_law.ki:.3f} "
      f"(control.lqr on the augmented plant gives the same)")
print(f"a {R_STEP:.0f} rad/s step: settling {1e3 * m.settling_time:.0f} ms, overshoot "
      f"{m.overshoot:.1f} %, peak voltage {u.max():.1f} V")


# %%
def lqr_run(log_rho):
    design = lqr_design(speed, Q, R * 10.0**log_rho, integral=True)
    res = ct.step_response(state_feedback_loop(speed, design) * R_STEP, t)
    y, u = np.asarray(res.outputs[:, 0])
    note = (f"ρ = {10.0**log_rho:.3g}: peak voltage {u.max():.1f} V"
            + (" — above the 12 V supply" if u.max() > 12.0 else ""))
    return Response(t, np.full_like(t, R_STEP), y, u, y_label="ω (rad/s)",
                    u_label="v (V)"), note


rho = w.FloatSlider(value=0.0, min=-3.0, max=3.0, step=0.25, description="log₁₀ ρ")
ResponseDashboard({"log_rho": rho}, lqr_run, title="LQR: Q from Bryson's rule, R × ρ",
                  footer="Small ρ: fast, but the voltage it asks for exceeds the supply.")

# %% [markdown]
# ## 6. The discrete design at the rig's sample time
#
# The board runs the law every 1 ms. The zero-order-hold model (`control.c2d`) and poles
# $z = e^{sT_s}$ give the discrete gains; `control.dlqr` does the same for the LQR.

# %%
# NBVAL_CHECK_OUTPUT
plant_d = ct.c2d(speed, TS, "zoh")
z_poles = np.exp(np.array(poles + [-60]) * TS)
law_d = place_poles(plant_d, z_poles, integral=True)
closed_d = state_feedback_loop(plant_d, law_d)
assert np.allclose(np.sort_complex(closed_d.poles()), np.sort_complex(z_poles), rtol=1e-9)
lqr_d = lqr_design(plant_d, Q, R, integral=True)
k = np.arange(300)
y_d = ct.step_response(closed_d * R_STEP, k * TS).outputs[0, 0]
y_c = ct.step_response(state_feedback_loop(speed, with_integral) * R_STEP,
                       k * TS).outputs[0, 0]
print(f"discrete pole placement: K = [{law_d.K[0]:.3f}, {law_d.K[1]:.4f}], "
      f"ki = {law_d.ki:.4f} (per s of summed error)")
print(f"discrete LQR: K = [{lqr_d.K[0]:.3f}, {lqr_d.K[1]:.4f}], ki = {lqr_d.ki:.3f}")
print(f"largest gap to the continuous design's step: {np.max(np.abs(y_d - y_c)):.1f} rad/s "
      f"of {R_STEP:.0f}")

# %% [markdown]
# ## 7. Robustness: margins at the plant input
#
# The LQR on *measured* states keeps Kalman's guarantee at the plant input: a phase margin of
# at least 60° and an infinite gain margin. On an observer's estimate that guarantee is gone
# (Doyle, 1978): the margins depend on the observer. Break the loop where the law drives the
# plant and compare.

# %%
# NBVAL_CHECK_OUTPUT
rows = {}
for name, gain in [("measured states", None), ("observer at −3000, −3500", L),
                   ("observer at −300, −350", observer_gain(speed, [-300, -350]))]:
    gm, pm, _, wpc = ct.margin(plant_input_loop(speed, lqr_law, gain))[:4]
    rows[name] = {"phase margin (°)": round(pm, 1),
                  "gain margin (dB)": "∞" if not np.isfinite(gm) else round(20 * np.log10(gm), 1)}
show(rows)
pm_measured = ct.margin(plant_input_loop(speed, lqr_law))[1]
assert pm_measured >= 60.0

# %% [markdown]
# ## Summary
#
# - The motor's equations are a state-space model whose eigenvalues are the transfer
#   function's poles; the linear model misses the rig's dead zone and friction.
# - Speed and current are controllable and observable from the speed; the angle is not
#   observable from the speed.
# - Placed poles and $\bar N$ track the model; an integrator tracks the loaded motor too.
# - An observer adds its own poles and leaves the state-feedback poles where they were.
# - Bryson's rule is a first $Q$ and $R$; $\rho$ trades speed against voltage.
# - On measured states the LQR has at least 60° of phase margin; an observer reduces it, the
#   more the slower it is.
