"""Every exercise graded three ways — reference solution, empty student version, wrong answers —
the checks written for exercises 02–04, and exercise 09's check cells on answers of every form.

Each ``solutions/<stem>.ipynb`` (but ``01_modelling``, which ``test_grading.py`` covers) has a
grading spec ``tests/exercises/<stem>.json``::

    {"wrong": {"<cell id>": "<replacement source>", ...},   # makes the wrong submission
     "expect_wrong": {"q1": 0, "q2": 1, ...},                # its points, every question
     "wrong_notes": ["substring of the gradebook notes", ...]}

All submissions go through ONE ``labkit grade`` call (a fresh kernel each, so the call is the
slow part of the suite); its duration is written to the terminal.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import re
import time
from pathlib import Path

import control as ct
import numpy as np
import pytest
from scipy.optimize import minimize

from conftest import needs_grader
from labkit import grading
from labkit.cli import main
from labkit.controllers import PID
from labkit.models import DCMotor
from labkit.tuning import (
    ga,
    harmony_search,
    pid_objective,
    relay_test,
    ultimate_gain,
    ziegler_nichols,
)

pytestmark = needs_grader  # grading refuses without bubblewrap: skipped, saying so

ROOT = Path(__file__).resolve().parents[2]
SOLUTIONS = ROOT / "solutions"
EXERCISES = ROOT / "exercises"
SPECS = Path(__file__).resolve().parents[1] / "exercises"
COVERED_ELSEWHERE = {"01_modelling"}           # tests/grading/test_batch.py
STEMS = sorted(p.stem for p in SOLUTIONS.glob("*.ipynb") if p.stem not in COVERED_ELSEWHERE)
GRADED = [s for s in STEMS if (SPECS / f"{s}.json").is_file()]
KINDS = ("reference", "empty", "wrong")


def _notebook(path: Path) -> dict:
    return json.loads(path.read_text())


def _spec(stem: str) -> dict:
    return json.loads((SPECS / f"{stem}.json").read_text())


def _questions(stem: str) -> list[str]:
    cells = _notebook(SOLUTIONS / f"{stem}.ipynb")["cells"]
    return [qid for kind, qid, _ in map(grading.cell_kind, cells) if kind == "check"]


# ---------------------------------------------------------------------------- the specs

@pytest.mark.parametrize("stem", STEMS)
def test_every_solution_has_a_grading_spec(stem):
    assert (SPECS / f"{stem}.json").is_file(), (
        f"solutions/{stem}.ipynb has no grading spec: write tests/exercises/{stem}.json "
        "(see this module's docstring)")


def test_every_spec_has_a_solution():
    orphans = sorted(p.name for p in SPECS.glob("*.json") if p.stem not in STEMS)
    assert not orphans, f"grading specs without a solution notebook: {orphans}"


@pytest.mark.parametrize("stem", GRADED)
def test_spec_names_existing_cells_and_every_question(stem):
    spec = _spec(stem)
    assert set(spec) == {"wrong", "expect_wrong", "wrong_notes"}
    ids = {c.get("id") for c in _notebook(SOLUTIONS / f"{stem}.ipynb")["cells"]}
    missing = sorted(set(spec["wrong"]) - ids)
    assert spec["wrong"] and not missing, f"{stem}.json edits cells that do not exist: {missing}"
    questions = _questions(stem)
    assert len(questions) == len(set(questions)), f"{stem}: a question has two check cells"
    assert sorted(spec["expect_wrong"]) == sorted(questions)
    assert spec["wrong_notes"] and all(isinstance(n, str) and n for n in spec["wrong_notes"])


# ---------------------------------------------------------------------------- one grade call

def _submission(tmp: Path, stem: str, kind: str) -> Path:
    if kind == "empty":
        nb = _notebook(EXERCISES / f"{stem}.ipynb")
    else:
        nb = _notebook(SOLUTIONS / f"{stem}.ipynb")
        edits = _spec(stem)["wrong"] if kind == "wrong" else {}
        for cell in nb["cells"]:
            if cell.get("id") in edits:
                cell["source"] = edits[cell["id"]]
    nb.setdefault("metadata", {})["labkit"] = {"assignment": stem}
    path = tmp / f"{stem}--{kind}.ipynb"
    path.write_text(json.dumps(nb))
    return path


@pytest.fixture(scope="module")
def gradebook(tmp_path_factory, request):
    if not GRADED:
        pytest.skip("no exercise has a grading spec")
    tmp = tmp_path_factory.mktemp("exercises")
    subs = [_submission(tmp, stem, kind) for stem in GRADED for kind in KINDS]
    out = tmp / "gradebook.csv"
    start = time.monotonic()
    assert main(["grade", *map(str, subs), "--solutions", str(SOLUTIONS), "--out", str(out),
                 "--cpu", "120", "--cell-cpu", "60", "--jobs", "2"]) == 0
    elapsed = time.monotonic() - start
    plugins = request.config.pluginmanager
    reporter, capture = plugins.get_plugin("terminalreporter"), plugins.get_plugin("capturemanager")
    if reporter is not None and capture is not None:
        with capture.global_and_fixture_disabled():
            reporter.write_line(f"\ntest_exercises: graded {len(subs)} submissions of "
                                f"{len(GRADED)} exercises in {elapsed:.1f} s")
    with open(out, newline="") as f:
        return {row["student"]: row for row in csv.DictReader(f)}


def _row(gradebook, stem: str, kind: str) -> dict:
    name = f"{stem}--{kind}"
    assert name in gradebook, f"no gradebook row for {name}: rows are {sorted(gradebook)}"
    return gradebook[name]


def _points(row, stem: str) -> dict[str, float]:
    return {q: float(row[f"{stem}:{q}"]) for q in _questions(stem)}


@pytest.mark.parametrize("stem", GRADED)
def test_reference_solution_gets_full_marks(gradebook, stem):
    row = _row(gradebook, stem, "reference")
    assert row["notes"] == ""
    assert float(row["total"]) == float(row["max"]) > 0, row["notes"]
    assert all(p > 0 for p in _points(row, stem).values()), row["notes"]


@pytest.mark.parametrize("stem", GRADED)
def test_empty_student_version_gets_zero_and_not_yet_answered(gradebook, stem):
    row = _row(gradebook, stem, "empty")
    assert float(row["total"]) == 0 and float(row["max"]) > 0, row["notes"]
    assert set(_points(row, stem).values()) == {0.0}, row["notes"]
    for q in _questions(stem):
        assert re.search(rf"(^|; ){re.escape(q)}: [^;]*not yet answered", row["notes"]), \
            f"{q} is not reported as not yet answered: {row['notes']}"
    assert "raised" not in row["notes"]   # an unanswered notebook runs without crashing


@pytest.mark.parametrize("stem", GRADED)
def test_wrong_answers_get_the_expected_points_and_notes(gradebook, stem):
    spec, row = _spec(stem), _row(gradebook, stem, "wrong")
    assert _points(row, stem) == {q: float(p) for q, p in spec["expect_wrong"].items()}, \
        row["notes"]
    missing = [n for n in spec["wrong_notes"] if n not in row["notes"]]
    assert not missing, f"notes lack {missing}; they are: {row['notes']}"


# ---------------------------------------------------------------------------- check_gains

@pytest.fixture(autouse=True)
def _empty_gradebook():
    grading.reset()
    yield
    grading.reset()


ZN = ziegler_nichols(1.0, 0.2, "PID")      # kp 0.6, ki 6, kd 0.015


def test_gains_pass_within_tolerance_in_any_form():
    assert grading.check_gains("q", [0.6 * 1.005, 6.0, 0.015], ZN, rel_tol=0.01).correct
    assert grading.check_gains("q", ZN, ZN).correct
    assert grading.check_gains("q", PID(*ZN), ZN).correct
    assert grading.check_gains("q", np.array(ZN), ZN, what="the rule").message.endswith(
        "are the rule")


def test_gains_misses_name_each_wrong_gain_and_the_direction():
    pi = ziegler_nichols(1.0, 0.2, "PI")
    msg = grading.check_gains("q", pi, ZN, what="the classic PID").message
    assert "your kp is 0.45, 25 % too low" in msg and "your kd is 0, 100 % too low" in msg
    assert "for the classic PID" in msg and "0.6" not in msg       # the answer is not given
    assert "it should be 0" in grading.check_gains("q", [0.6, 6.0, 0.1], (0.6, 6.0, 0.0)).message


def test_gains_refuse_what_is_not_a_gain_set_without_raising():
    assert grading.check_gains("q", None, ZN).message == grading.NOT_ANSWERED
    assert "have 2 values; give 3: kp, ki, kd" in grading.check_gains("q", [1, 2], ZN).message
    assert "not numbers" in grading.check_gains("q", "abc", ZN).message
    assert "not all finite" in grading.check_gains("q", [1, np.nan, 0], ZN).message


# ---------------------------------------------------------------------------- check_tuning

@pytest.fixture(scope="module")
def delayed_loop():
    """Notebook 06's loop: the paper's motor, a 10 ms delay, PID with N = 100, 2 s at 1 ms."""
    G = DCMotor.preset("datadriven_pmdc").speed_tf()
    objective = pid_objective(G * ct.tf(*ct.pade(0.01, 5)), np.arange(2001) * 1e-3,
                              template=PID(0.0, 0.0, 0.0, N=100.0))
    return objective, np.array(ultimate_gain(G, delay=0.01).ziegler_nichols("PID"))


def test_tuning_reports_overshoot_and_settling_against_the_spec(delayed_loop):
    objective, zn = delayed_loop
    spec = {"max_overshoot": 2.0, "max_settling": 1.0}
    assert grading.check_tuning("q", 0.7 * zn, objective, **spec).correct
    over = grading.check_tuning("q", zn, objective, **spec).message
    assert "give overshoot 7.23 % (target under 2 %)" in over
    slow = grading.check_tuning("q", zn * [0.5, 0.2, 0.5], objective, **spec).message
    assert "settling time more than 2 s (target under 1 s)" in slow
    unstable = grading.check_tuning("q", 3.0 * zn, objective, **spec)
    assert not unstable.correct and "make the loop unstable" in unstable.message


def test_tuning_compares_the_cost_with_the_best_known_and_counts_the_budget(delayed_loop):
    objective, zn = delayed_loop
    zn_cost = objective(zn)
    assert grading.check_tuning("q", zn, objective, best_cost=zn_cost / 1.2, within=0.25).correct
    miss = grading.check_tuning("q", zn, objective, best_cost=zn_cost / 2, within=0.25).message
    assert "ITAE" in miss and "100 % above the best known" in miss
    assert "(target at most 25 % above)" in miss
    result = harmony_search(objective, [(0.0, 2.0), (0.0, 100.0), (0.0, 0.1)],
                            improvisations=40, seed=0)        # 10 + 40 evaluations
    assert grading.check_tuning("q", result, objective, best_cost=result.cost,
                                budget=50).correct
    over = grading.check_tuning("q", result, objective, best_cost=result.cost, budget=49)
    assert not over.correct and "found with 50 objective evaluations (budget 49)" in over.message
    bare = grading.check_tuning("q", result.x, objective, best_cost=result.cost, budget=50)
    assert not bare.correct and "store the result of labkit's ga" in bare.message


def test_tuning_never_raises_on_a_bad_answer(delayed_loop):
    objective, _ = delayed_loop
    assert grading.check_tuning("q", None, objective).message == grading.NOT_ANSWERED
    assert "have 2 values" in grading.check_tuning("q", (1.0, 2.0), objective).message
    assert "not numbers" in grading.check_tuning("q", {"kp": 1}, objective).message


def test_tuning_repeats_the_search_and_counts_its_evaluations_itself(delayed_loop):
    objective, _ = delayed_loop
    result = harmony_search(objective, [(0.0, 2.0), (0.0, 100.0), (0.0, 0.1)],
                            improvisations=40, seed=0)
    honest = grading.check_tuning("q", result, objective, best_cost=result.cost, budget=50)
    assert honest.correct and "found with 50 objective evaluations" in honest.message
    # the claimed count is not read: a result that says 1 is counted by its settings
    claimed = dataclasses.replace(result, evaluations=1)
    assert "found with 50 objective evaluations" in grading.check_tuning(
        "q", claimed, objective, best_cost=result.cost, budget=50).message
    # nor the claimed gains: the grader's repeat gives this seed's, whatever x says
    better = dataclasses.replace(result, x=np.array([0.5, 6.0, 0.01]))
    assert f"kp = {result.x[0]:.4g}" in grading.check_tuning(
        "q", better, objective, best_cost=result.cost, budget=50).message
    # a search far over the budget is refused before anything runs
    huge = dataclasses.replace(result, settings={**result.settings, "improvisations": 10**9})
    assert "(budget 50)" in grading.check_tuning("q", huge, objective, best_cost=1.0,
                                                 budget=50).message


# ---------------------------------------------------------------------------- fairness

def _check_cell(stem: str, question: str) -> str:
    cells = _notebook(SOLUTIONS / f"{stem}.ipynb")["cells"]
    return next("".join(c["source"]) for c in cells
                if grading.cell_kind(c)[:2] == ("check", question))


def _run_check(stem: str, question: str, **answers) -> grading.Result:
    grading.reset()
    exec(compile(_check_cell(stem, question), f"<{stem} {question}>", "exec"), dict(answers))
    return grading.GRADEBOOK[question]


def test_a_relay_estimate_passes_exercise_03_with_any_reasonable_hysteresis():
    """The band follows from the method: a relay's describing function reads Ku low and Tu
    long, the more the wider the hysteresis (the text says −5 % without, −17 % at 0.1)."""
    G = DCMotor.preset("datadriven_pmdc").speed_tf()
    model = ultimate_gain(G, delay=0.01)
    errors = {}
    for h in (0.0, 0.02, 0.05, 0.1):
        relay = relay_test(G, delay=0.01, hysteresis=h)
        errors[h] = (relay.Ku / model.Ku - 1, relay.Tu / model.Tu - 1)
        assert _run_check("03_ziegler_nichols", "q1", Ku=relay.Ku).correct, h
        assert _run_check("03_ziegler_nichols", "q2", Tu=relay.Tu).correct, h
    assert errors[0.0][0] == pytest.approx(-0.05, abs=0.01)
    assert errors[0.1][0] == pytest.approx(-0.17, abs=0.01)
    assert errors[0.1][1] == pytest.approx(0.06, abs=0.01)
    # and the band still catches a period in rad/s or a gain off by a factor
    assert not _run_check("03_ziegler_nichols", "q2", Tu=2 * np.pi / model.Tu).correct
    assert not _run_check("03_ziegler_nichols", "q1", Ku=0.8 * model.Ku).correct


def _exercise_04_itae():
    G = DCMotor.preset("datadriven_pmdc").speed_tf()
    return G, pid_objective(G * ct.tf(*ct.pade(0.01, 5)), np.arange(2000) * 1e-3,
                            cost="itae", template=PID(0.0, 0.0, 0.0, N=100.0))


def test_exercise_04_best_known_itae_is_what_nelder_mead_finds():
    """The checks of q2 and q3 state the best known ITAE instead of searching for it on
    every submission: it must be what the search they describe finds."""
    G, objective = _exercise_04_itae()
    found = minimize(objective, np.array(ultimate_gain(G, delay=0.01).ziegler_nichols("PID")),
                     method="Nelder-Mead",
                     options={"xatol": 1e-8, "fatol": 1e-12, "maxfev": 3000}).fun
    for question in ("q2", "q3"):
        stated = re.search(r"^_best = ([-+.\de]+)$", _check_cell("04_ga_hs", question), re.M)
        assert stated, f"exercise 04 {question}: no '_best = …' line in its check cell"
        assert float(stated.group(1)) == pytest.approx(found, rel=1e-5), question


def test_exercise_04_q2_passes_every_seed_of_both_methods_and_not_ziegler_nichols():
    """What the text claims: the 75 % band is reached by every seed (checked here on five of
    each method), while the Ziegler–Nichols PID is about 20 times the best ITAE."""
    G, objective = _exercise_04_itae()
    bounds = [(0.0, 2.0), (0.0, 100.0), (0.0, 0.1)]
    # The check grades the search a result records by running it again (its gains, not the
    # result's): a student's run with another seed is seed 0's result with that seed in its
    # settings, and each seed's search runs once, in the check.
    for first in (harmony_search(objective, bounds, memory_size=10, improvisations=1240,
                                 seed=0),
                  ga(objective, bounds, population=50, generations=25, seed=0)):
        for seed in range(5):
            result = dataclasses.replace(first, settings={**first.settings, "seed": seed})
            check = _run_check("04_ga_hs", "q2", result=result)
            assert check.correct, (result.method, seed, check.message)
            if seed == 0:   # the check's own run is the student's, gain for gain
                gains = re.search(r"your gains \((.*?)\)", check.message).group(1)
                said = [float(v) for v in re.findall(r"= ([-+.\de]+)", gains)]
                assert said == pytest.approx(list(first.x), rel=1e-3), (gains, first.x)
    zn = np.array(ultimate_gain(G, delay=0.01).ziegler_nichols("PID"))
    miss = grading.check_tuning("q", zn, objective, best_cost=1.2456e-3, within=0.75).message
    zn_itae = float(re.search(r"ITAE ([-+.\de]+),", miss).group(1))
    assert zn_itae == pytest.approx(20 * 1.2456e-3, rel=0.05)


def test_exercise_09_passes_every_honest_form_of_an_answer_and_names_typical_misses():
    """The check cells as the grader runs them: a law or its gains, control.acker's gains,
    LQR weights written out by hand with R scaled, an observer with complex poles — each
    passes; the misses a student makes get notes that say what to change."""
    from labkit.analysis.state_space import bryson, observer_gain, place_poles

    speed = DCMotor.preset("lab_pmdc_12v").ss()
    poles = [-180 + 100j, -180 - 100j, -2500]
    law = place_poles(speed, poles, integral=True)
    for answer in (law, [*law.K, law.ki], place_poles(speed, poles, integral=True,
                                                       method="acker")):
        check = _run_check("09_state_space", "q1", law=answer)
        assert check.correct, check.message
    for gain in (observer_gain(speed, [-8000 + 2000j, -8000 - 2000j]),
                 observer_gain(speed, [-7500, -7500.001]).reshape(2, 1)):
        check = _run_check("09_state_space", "q2", L=gain)
        assert check.correct, check.message
    Q = np.diag([1 / 2.0**2, 1 / 50.0**2, 1 / 0.25**2])
    for R in (np.array([[1 / 144]]), 2.0 / 144):
        check = _run_check("09_state_space", "q3", Q=Q, R=R)
        assert check.correct, check.message
    assert _run_check("09_state_space", "q4", obsv_rank=2).correct
    # the misses
    lesson = place_poles(speed, [-100 + 75j, -100 - 75j, -2500], integral=True)
    assert "settling time 30.5 ms (target under 25 ms)" in _run_check(
        "09_state_space", "q1", law=lesson).message
    assert "has 4 gains; give 3 gains" in _run_check(
        "09_state_space", "q1", law=[1.0, 2.0, 3.0, 4.0]).message
    assert "your observer is unstable" in _run_check(
        "09_state_space", "q2", L=-observer_gain(speed, [-8000, -9000])).message
    assert "your Q is 2 × 2" in _run_check(
        "09_state_space", "q3", Q=np.diag([0.25, 4e-4]), R=1 / 144).message
    # what the question says: the lesson's Bryson weights take 42 ms, and an R a thousand
    # times cheaper barely speeds them up (the integrator's weight sets the speed)
    for rho, settling in ((1.0, "41.7 ms"), (1e-3, "41.3 ms")):
        assert f"gives settling time {settling} (target under 25 ms)" in _run_check(
            "09_state_space", "q3", Q=bryson([2.0, 50.0, 0.5], 12.0)[0], R=rho / 144).message
    assert not _run_check("09_state_space", "q4", obsv_rank=3).correct
