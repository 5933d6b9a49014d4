# %% [markdown]
# # 10 — Your lab report, regenerated from your recordings
#
# **After this notebook you can**
# - turn your own recordings into the figures and tables of a lab report, in one run;
# - rerun it after a new recording and get the whole report again — and, from the same data,
#   the same bytes, so a report can be checked.
#
# **It assumes** notebooks 02 (identification), 04 (tuning from a step) and 09 (recording).
#
# **Data source.** `SOURCE` says where the report's recordings come from (notebook 02;
# `LABKIT_SOURCE` overrides it): `"recorded"`, the shipped ones; a folder of your own
# recordings (`labkit rig record step --out my_recordings/step.csv`, and `prbs`), or a rig,
# which records them now. The report is built from the standard step (`lab.step()`) and
# pseudo-random test (`lab.prbs()`). `REPORT` is the folder the report goes to.
#
# The instructor's version of this is `make report`, which regenerates the course's own report
# (the source papers' tables beside labkit's) into `reports/`.

# %%
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

from labkit.sources import source
from labkit.controllers import PID
from labkit.sim import closed_loop
from labkit.identify import arx
from labkit.plots import use_style, response_figure
from labkit.report import markdown_table, save_figure, save_table
from labkit.course.tables import show
from labkit.tuning import reaction_curve

use_style()
SOURCE = "recorded"
lab = source(SOURCE)
REPORT = Path(tempfile.mkdtemp(prefix="my-lab-report-"))
written = []

# %% [markdown]
# ## 1. The recordings
#
# One figure each, as recorded. `save_figure` writes a PNG for the screen and an SVG for a
# printed report.

# %%
step, prbs = lab.step(), lab.prbs()
for data in (step, prbs):
    written += save_figure(data.plot(), REPORT, f"recording_{data.name}")
step.plot()

# %% [markdown]
# ## 2. The step: reaction curve and a PI from it

# %%
# NBVAL_CHECK_OUTPUT
curve = reaction_curve(step)
gains = curve.simc()
step_table = pd.DataFrame({"value": {"K (rad/s per V)": curve.K, "L (s)": curve.L,
                                     "T (s)": curve.T, "SIMC kp (V·s/rad)": gains.kp,
                                     "SIMC ki (V/rad)": gains.ki}})
show(step_table)
written += save_table(step_table, REPORT, "step_analysis", "Reaction curve and SIMC PI")

# %% [markdown]
# ## 3. A model from the pseudo-random test

# %%
# NBVAL_CHECK_OUTPUT
est, val = prbs.split(0.7)
model = arx(est, na=2, nb=2, nk=1)
fit_table = pd.DataFrame({"ARX(2,2,1)": model.compare(val)}).T
fit_table.columns = ["validation fit (%)", "validation MSE (rad/s)²"]
show(fit_table)
written += save_table(fit_table, REPORT, "model_fit", "Identified model, free run on validation data")

# %% [markdown]
# ## 4. The loop: what the model predicts for the PI

# %%
# NBVAL_CHECK_OUTPUT
t = np.arange(400) * 1e-3
pid = PID(gains.kp, gains.ki, Ts=1e-3, u_min=0.0, u_max=12.0)
predicted = closed_loop(model, pid, t, r=200.0, label="ARX model")
m = predicted.metrics()
loop_table = pd.DataFrame({"ARX model": m.row()}).T
show(loop_table)
written += save_table(loop_table, REPORT, "closed_loop", "SIMC PI predicted on the model")
fig = response_figure([predicted], title="SIMC PI on the identified model, 200 rad/s step")
written += save_figure(fig, REPORT, "closed_loop")
fig

# %% [markdown]
# ## 5. The report's front page
#
# A Markdown page that embeds the tables and links the figures: open it in JupyterLab, or
# convert it with any Markdown tool.

# %%
# NBVAL_CHECK_OUTPUT
front = [f"# Lab report: {step.name} and {prbs.name}", "",
         f"Recordings ({lab!r}): `{step.name}` ({step.description}) and `{prbs.name}` "
         f"({prbs.description}).", ""]
for title, table in (("Step analysis", step_table), ("Model", fit_table),
                     ("Closed loop (predicted)", loop_table)):
    front += [f"## {title}", "", markdown_table(table)]
front += ["![closed loop](closed_loop.png)", ""]
(REPORT / "README.md").write_text("\n".join(front), encoding="utf-8")
written.append(REPORT / "README.md")
print("\n".join(sorted(p.name for p in written)))

# %% [markdown]
# ## Try this
# - Point `SOURCE` at a folder of your own recordings and run all cells.
# - Add the measured closed loop (`lab.closed_loop(pid, 200.0, 0.4)`, on a rig or the shipped
#   data's virtual board) to section 4 and a table comparing it with the prediction.
#
# ## Summary
# A report is a function of its recordings: keep the recordings, rerun this notebook, and
# every figure and table comes back the same.
