"""Generate the shared state-feedback test vectors from labkit.controllers.StateFeedbackLaw.

Writes ``vectors/state_feedback.json`` (for any implementation) and
``state_feedback_vectors.h`` (the same numbers as C++ literals). Each case is a law (the
discrete model Ad, Bd, C of the lab motor at Ts = 1 ms, gains K, kᵢ, observer gain L,
limits, anti-windup) closing the loop on the zero-order-hold motor: the references r, the
measurements y (the motor's speed plus noise) and the law's outputs u, tick by tick, and the
law's final state. The coefficients, r and y are float32-exact (what the board receives),
so the vectors do not depend on the last bit of a matrix exponential, and the float law
gets the very same inputs; ``StateFeedback<double>`` must give u bit for bit.

Run from the repository root::

    .venv/bin/python firmware/test/make_state_feedback_vectors.py [OUTDIR]

OUTDIR defaults to ``firmware/test``.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import control as ct
import numpy as np

from labkit.analysis.state_space import bryson, lqr_design, observer_gain, place_poles
from labkit.controllers import StateFeedbackLaw
from labkit.models import DCMotor

N_STEPS = 300
TS = 1e-3


def _f32(x) -> float:
    return float(np.float32(x))


def _design(model: str):
    """The lab motor's discrete model, a discrete design and an observer, float32-rounded."""
    motor = DCMotor.preset("lab_pmdc_12v")
    plant = ct.c2d(motor.ss(model), TS, "zoh")
    n = plant.nstates
    if model == "speed":
        q, r = bryson([2.0, 50.0, 0.5], 12.0)          # notebook 01e §5, at the sample time
        law = lqr_design(plant, q, r, integral=True)
        obs = observer_gain(plant, np.exp(np.array([-3000.0, -3500.0]) * TS))
    else:                                              # position: (i, ω, θ), y = θ
        poles = np.exp(np.array([-40 + 30j, -40 - 30j, -60.0, -2500.0]) * TS)
        law = place_poles(plant, poles, integral=True)
        obs = observer_gain(plant, np.exp(np.array([-3000.0, -3200.0, -400.0]) * TS))
    return {"n": n,
            "Ad": [[_f32(plant.A[i, j]) for j in range(n)] for i in range(n)],
            "Bd": [_f32(plant.B[i, 0]) for i in range(n)],
            "C": [_f32(plant.C[0, j]) for j in range(n)],
            "K": [_f32(k) for k in law.K], "ki": _f32(law.ki),
            "L": [_f32(x) for x in obs], "Ts": _f32(TS)}


def _reference(kind: str) -> list[float]:
    shape = {"step": lambda k: 100.0,
             "big_step": lambda k: 400.0,
             "reversal": lambda k: 250.0 if k < N_STEPS // 2 else -250.0,
             "sine": lambda k: 120.0 + 80.0 * math.sin(2 * math.pi * k / 100.0),
             "position": lambda k: 2.0 if k >= 10 else 0.0}
    return [_f32(shape[kind](k)) for k in range(N_STEPS)]


# name, model, reference, noise (output units), limits (u_min, u_max), anti_windup,
# plant's initial state (the observer starts at 0), seed
CASES = [
    ("plain", "speed", "step", 0.5, (-12.0, 12.0), "clamp", None, 1),
    ("saturating_clamp", "speed", "reversal", 0.5, (-6.0, 6.0), "clamp", None, 2),
    ("saturating_none", "speed", "big_step", 0.5, (-6.0, 6.0), "none", None, 3),
    ("observer_away", "speed", "step", 0.2, (-12.0, 12.0), "clamp", (0.8, 60.0), 4),
    ("upper_only", "speed", "sine", 1.0, (None, 4.0), "clamp", None, 5),
    ("lower_only", "speed", "reversal", 1.0, (-3.0, None), "clamp", None, 6),
    ("unlimited", "speed", "sine", 0.3, (None, None), "clamp", (0.0, -20.0), 7),
    ("position_three_states", "position", "position", 0.001, (-12.0, 12.0), "clamp", None, 8),
]


def generate() -> list[dict]:
    cases = []
    for name, model, ref_kind, noise, (lo, hi), aw, x0, seed in CASES:
        d = _design(model)
        law = StateFeedbackLaw(d["Ad"], d["Bd"], d["C"], d["K"], d["ki"], d["L"], d["Ts"],
                               u_min=lo, u_max=hi, anti_windup=aw)
        a, b, c = d["Ad"], d["Bd"], d["C"]   # the motor: the same float32-exact ZOH model
        n = d["n"]
        x = [0.0] * n if x0 is None else [float(v) for v in x0] + [0.0] * (n - len(x0))
        rng = np.random.default_rng(seed).standard_normal(N_STEPS)
        refs, ys, us = _reference(ref_kind), [], []
        for k in range(N_STEPS):
            y = _f32(sum(c[j] * x[j] for j in range(n)) + noise * float(rng[k]))
            u = law.update(refs[k], y)
            ys.append(y)
            us.append(u)
            x = [sum(a[i][j] * x[j] for j in range(n)) + b[i] * u for i in range(n)]
        cases.append({"name": name, "n": n, "Ad": d["Ad"], "Bd": d["Bd"], "C": d["C"],
                      "K": d["K"], "ki": d["ki"], "L": d["L"], "Ts": d["Ts"],
                      "u_min": lo, "u_max": hi, "anti_windup": aw,
                      "r": refs, "y": ys, "u": us,
                      "final_integral": law.integral, "final_estimate": list(law.estimate)})
    return cases


def _lit(x: float | None) -> str:
    if x is None:
        return "0.0"
    assert math.isfinite(x)
    return repr(float(x))  # shortest repr: round-trips exactly through a C++ double literal


def _arr(values, size: int = 3) -> str:
    padded = list(values) + [0.0] * (size - len(values))
    return "{" + ", ".join(_lit(v) for v in padded) + "}"


def to_json(cases: list[dict]) -> str:
    doc = {
        "note": "generated by firmware/test/make_state_feedback_vectors.py from "
                "labkit.controllers.StateFeedbackLaw (float64, from rest, observer at 0) on "
                "the lab motor's ZOH model at 1 ms; Ad row-major; u_min/u_max null = "
                "unlimited; coefficients, r and y are float32-exact",
        "cases": cases,
    }
    return json.dumps(doc, indent=1) + "\n"


def to_header(cases: list[dict]) -> str:
    out = ["// Generated by firmware/test/make_state_feedback_vectors.py from "
           "labkit.controllers.StateFeedbackLaw -- do not edit.",
           "// Same numbers as vectors/state_feedback.json; arrays padded to 3 states.",
           "#ifndef LABKIT_STATE_FEEDBACK_VECTORS_H", "#define LABKIT_STATE_FEEDBACK_VECTORS_H",
           "",
           "struct StateFeedbackCase {",
           "    const char* name;",
           "    int n;",
           "    double ad[9];",
           "    double bd[3], c[3], k[3];",
           "    double ki;",
           "    double l[3];",
           "    double Ts;",
           "    bool has_min; double u_min;",
           "    bool has_max; double u_max;",
           "    bool clamp;",
           "    int steps;",
           "    const double* r;",
           "    const double* y;",
           "    const double* u;",
           "    double final_integral;",
           "    double final_estimate[3];",
           "};", ""]
    for i, c in enumerate(cases):
        for key in ("r", "y", "u"):
            vals = ", ".join(_lit(x) for x in c[key])
            out.append(f"static const double sf_{key}_{i}[] = {{{vals}}};")
    out += ["", "static const StateFeedbackCase STATE_FEEDBACK_CASES[] = {"]
    for i, c in enumerate(cases):
        ad = [v for row in c["Ad"] for v in row]
        out.append(
            f'    {{"{c["name"]}", {c["n"]}, {_arr(ad, 9)}, {_arr(c["Bd"])}, {_arr(c["C"])}, '
            f'{_arr(c["K"])}, {_lit(c["ki"])}, {_arr(c["L"])}, {_lit(c["Ts"])}, '
            f'{str(c["u_min"] is not None).lower()}, {_lit(c["u_min"])}, '
            f'{str(c["u_max"] is not None).lower()}, {_lit(c["u_max"])}, '
            f'{str(c["anti_windup"] == "clamp").lower()}, {len(c["r"])}, sf_r_{i}, sf_y_{i}, '
            f'sf_u_{i}, {_lit(c["final_integral"])}, {_arr(c["final_estimate"])}}},')
    out += ["};", f"static const int STATE_FEEDBACK_CASE_COUNT = {len(cases)};", "", "#endif",
            ""]
    return "\n".join(out)


def main(argv: list[str]) -> None:
    outdir = Path(argv[1]) if len(argv) > 1 else Path(__file__).resolve().parent
    cases = generate()
    (outdir / "vectors").mkdir(parents=True, exist_ok=True)
    (outdir / "vectors" / "state_feedback.json").write_text(to_json(cases))
    (outdir / "state_feedback_vectors.h").write_text(to_header(cases))


if __name__ == "__main__":
    main(sys.argv)
