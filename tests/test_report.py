"""``labkit report`` / ``make report``: deterministic figures and tables, with a README."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import control as ct
import numpy as np
import pandas as pd
import pytest

from labkit._base.computed_once import FOLDER_VARIABLE
from labkit.cli import main
from labkit.course import setups
from labkit.course.papers import datadriven_pmdc, npid_leadscrew, sedc_ga, slide_imc
from labkit.models import DCMotor, LeadScrewServo
from labkit.models._leadscrew import INCH
from labkit.report import build, items, markdown_table
from labkit.tuning import ga


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """``labkit report`` in a fresh process, as ``make report`` runs it: its folder and files."""
    a = tmp_path_factory.mktemp("a")
    cli = subprocess.run([sys.executable, "-m", "labkit.cli", "report", "--out", str(a)],
                         stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                         timeout=600)
    assert cli.returncode == 0, f"labkit report failed:\n{cli.stdout}"
    return a, sorted(a.iterdir())


@pytest.mark.long  # a second whole build: make test-all
def test_two_builds_give_the_same_files_byte_for_byte(built, tmp_path, monkeypatch):
    """``build`` in this process gives what the command gave, byte for byte."""
    monkeypatch.delenv(FOLDER_VARIABLE, raising=False)   # every search run again, here
    a, files_a = built
    files_b = build(tmp_path)
    names = [p.relative_to(tmp_path) for p in files_b]  # the files build() says it wrote
    assert sorted(p.relative_to(a) for p in files_a) == sorted(names)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(str(n) for n in names)
    for name in names:
        assert (a / name).read_bytes() == (tmp_path / name).read_bytes(), name
    kinds = {p.suffix for p in files_a}
    assert kinds == {".png", ".svg", ".csv", ".md"}


def test_readme_lists_every_file_and_its_notebook(built):
    a, files = built
    readme = (a / "README.md").read_text()
    for path in files:
        if path.name != "README.md":
            assert f"`{path.name}`" in readme
    for item in items():
        assert item.notebook in readme and item.description in readme


def test_table_iv_csv_has_paper_and_labkit_values(built):
    a, _ = built
    table = pd.read_csv(a / "table_iv_sedc.csv").set_index(["row", "quantity"])
    assert {"paper", "labkit"} <= set(table.columns)
    rise = table.loc[("tuned", "rise time (s)")]
    assert rise["paper"] == 0.0663
    assert rise["labkit"] == pytest.approx(0.0663, rel=0.03)
    assert table.loc[("conventional", "overshoot (%)"), "paper"] == 59.2


def test_identification_tables_match_the_papers_story(built):
    a, _ = built
    eq = pd.read_csv(a / "eq6_vs_eq8.csv").set_index("coefficient")
    assert eq.loc["a1", "labkit"] == pytest.approx(11, rel=0.02)
    assert eq.loc["a0", "labkit"] == pytest.approx(1010, rel=0.02)
    t2 = pd.read_csv(a / "leadscrew_table2.csv").set_index("model")
    assert t2.loc["second-order model", "paper MSE"] == 0.1973
    ours = t2["labkit MSE (in/s)²"]
    assert ours["nonlinear ARX model"] < ours["second-order model"]  # NARX wins, as in the paper


def _comparison(folder, stem):
    """A paper-vs-labkit table of the report, indexed by (row, quantity)."""
    return pd.read_csv(folder / f"{stem}.csv").set_index(["row", "quantity"])


COMPARISONS = ["table_iv_sedc", "ga_datadriven_tables5_7", "ga_table_iv_iae", "npid_table4",
               "imc_prerolling_paper"]


@pytest.mark.parametrize("stem", COMPARISONS)
def test_every_paper_table_shows_paper_labkit_and_their_difference(built, stem):
    table = _comparison(built[0], stem)
    assert {"paper", "labkit", "difference", "relative"} <= set(table.columns)
    assert np.isfinite(table["labkit"]).all()
    given = table["paper"].notna()
    paper, ours = table.loc[given, "paper"], table.loc[given, "labkit"]
    # The CSV holds 10 significant digits of each column: compare at that precision.
    slack = 1e-8 * np.maximum(paper.abs(), ours.abs())
    assert (np.abs(table.loc[given, "difference"] - (ours - paper)) <= slack).all()
    assert (table.loc[~given, "relative"] == "paper gives none").all()


def test_ga_tables_hold_the_papers_numbers_and_labkits(built):
    table = _comparison(built[0], "ga_datadriven_tables5_7")
    gains = datadriven_pmdc.DATADRIVEN_PID
    auto, paper_ga = gains["auto-tuned"], gains["GA (ITAE)"]
    assert table.loc[("GA (Table 6 gains)", "ITAE"), "paper"] == paper_ga["itae"] == 0.3102
    assert table.loc[("auto-tuned (Table 5 gains)", "settling time (s)"), "paper"] == 1.889
    for key, name in (("kp", "kp"), ("ki", "ki"), ("kd", "kd"), ("rise_time", "rise time (s)"),
                      ("overshoot", "overshoot (%)")):
        assert table.loc[("labkit GA, same set-up", name), "paper"] == paper_ga[key]
    assert auto["overshoot"] == table.loc[("auto-tuned (Table 5 gains)", "overshoot (%)"),
                                          "paper"]
    ours = table["labkit"]
    # The ITAE of each gain set, recomputed here by python-control; labkit's GA rerun with
    # the report's settings gives the same gains.
    rerun = ga(datadriven_pmdc.datadriven_itae_objective(), datadriven_pmdc.DATADRIVEN_GA_BOUNDS,
               **datadriven_pmdc.DATADRIVEN_GA)
    for row, gains in (("GA (Table 6 gains)", (paper_ga["kp"], paper_ga["ki"], paper_ga["kd"])),
                       ("labkit GA, same set-up", tuple(rerun.x))):
        assert ours[(row, "ITAE")] == pytest.approx(_itae_by_python_control(gains, paper_ga["N"]),
                                                    rel=1e-3)
    assert ours[("labkit GA, same set-up", "ki")] == pytest.approx(rerun.x[1], rel=1e-9)
    assert rerun.x[1] == pytest.approx(datadriven_pmdc.DATADRIVEN_GA_BOUNDS[1][1])  # on its bound
    # The paper's 2 s rise cannot come from its plant: labkit's loop rises in under 1 ms.
    assert ours[("GA (Table 6 gains)", "rise time (s)")] < 1e-3

    iv = _comparison(built[0], "ga_table_iv_iae")
    row = sedc_ga.TABLE_IV_SEDC["GA (IAE)"]
    sim = "paper's gains, simulated"
    assert iv.loc[(sim, "rise time (s)"), "paper"] == row["rise_time"] == 0.03357
    assert iv.loc[(sim, "overshoot (%)"), "paper"] == 19.88
    assert iv.loc[("labkit GA", "kp"), "paper"] == 5.0
    # Notebook 05: the paper's gains reproduce its row (rise to 1 %, overshoot within 0.5 pp);
    # labkit's IAE-only GA runs to both bounds with a lower IAE.
    assert iv.loc[(sim, "rise time (s)"), "labkit"] == pytest.approx(0.03357, rel=0.01)
    assert abs(iv.loc[(sim, "overshoot (%)"), "difference"]) < 0.5
    assert iv.loc[("labkit GA", "kp"), "labkit"] == pytest.approx(100.0)
    assert iv.loc[("labkit GA", "IAE"), "labkit"] < iv.loc[(sim, "IAE"), "labkit"]


def _itae_by_python_control(gains, big_n) -> float:
    """ITAE of a unit speed step of eq. 8 under a PID, by python-control alone, on the
    paper's objective grid (10 s at 0.01 s, the trapezoidal rule)."""
    kp, ki, kd = gains
    loop = ct.feedback(ct.tf([kp + kd * big_n, kp * big_n + ki, ki * big_n], [1, big_n, 0])
                       * DCMotor.preset("datadriven_pmdc").speed_tf(), 1)
    t = np.arange(1000) * 0.01
    e = 1.0 - ct.forced_response(loop, t, np.ones_like(t)).outputs
    return float(np.trapezoid(t * np.abs(e), t))


def test_ziegler_nichols_tables_match_notebook_04(built):
    a = built[0]
    ku = pd.read_csv(a / "zn_ultimate_gain.csv").set_index("method")
    delayed = ku.loc["model: phase crossover with a 10 ms delay"]
    # Ku is the gain margin of the delayed loop and Tu = 2π/ω180, both from python-control.
    gm, _, w180, _ = ct.margin(setups.delayed_pmdc())
    assert delayed["Ku"] == pytest.approx(gm, rel=1e-6)
    assert delayed["Tu (s)"] == pytest.approx(2 * np.pi / w180, rel=1e-6)
    # Experiments within a few percent of the model: relay (describing function) and sweep.
    assert abs(ku.loc["relay test, d = 1, 10 ms delay", "Ku vs model (%)"]) < 10
    assert abs(ku.loc["P-gain sweep, sampled at 10 ms (kp 0.5–3)", "Ku vs model (%)"]) < 5
    rules = pd.read_csv(a / "zn_rules.csv").set_index(["rule", "kind"])
    # Notebook 04: the classic and Table II PIDs overshoot 5–8 %; Tyreus–Luyben not at all,
    # and settles at least twice as slowly.
    for rule in ("classic", "paper"):
        assert 5 < rules.loc[(rule, "PID"), "overshoot (%)"] < 8
    assert rules.loc[("tyreus-luyben", "PID"), "overshoot (%)"] < 0.5
    assert (rules.loc[("tyreus-luyben", "PID"), "settling (s)"]
            > 2 * rules.loc[("classic", "PID"), "settling (s)"])


def test_harmony_search_tables_match_notebook_06(built):
    a = built[0]
    hs = pd.read_csv(a / "hs_ga_zn.csv").set_index("tuning")
    assert np.isfinite(hs.drop(columns="simulations")).all().all()
    zn = hs.loc["Ziegler–Nichols PID", "ITAE"]
    for optimiser in ("genetic algorithm", "harmony search"):  # both far below ZN's ITAE
        assert hs.loc[optimiser, "ITAE"] < zn / 10
    # The same searches rerun here: the table's ITAE is the search's best cost, its budget
    # the evaluations each search reports.
    again_hs, again_ga = setups.hs_and_ga()
    assert hs.loc["harmony search", "ITAE"] == pytest.approx(again_hs.cost, rel=1e-9)
    assert hs.loc["genetic algorithm", "ITAE"] == pytest.approx(again_ga.cost, rel=1e-9)
    assert list(hs["simulations"]) == [1, again_ga.evaluations, again_hs.evaluations]
    beta = pd.read_csv(a / "eq20_beta.csv").set_index("β")
    assert list(beta.index) == pytest.approx(np.linspace(0.1, 0.9, 9))
    assert np.isfinite(beta).all().all()
    # A large β buys a smaller overshoot with a longer ts − tr (notebook 06's table).
    assert beta.loc[0.9, "overshoot (%)"] < beta.loc[0.1, "overshoot (%)"]
    assert beta.loc[0.9, "ts − tr (ms)"] > beta.loc[0.2, "ts − tr (ms)"]


def test_npid_table_4_holds_the_papers_numbers_and_labkits(built):
    table = _comparison(built[0], "npid_table4")
    names = {"rise_time": "rise time (s)", "settling_time": "settling time (s)",
             "overshoot": "overshoot (%)"}
    full_drive_rise = _full_drive_rise(7.0)
    for kind in ("PID", "NPID"):
        for source in ("labkit HS", "paper's Table 3 gains"):
            for key, name in names.items():
                line = table.loc[(f"{kind}, {source}", name)]
                paper = npid_leadscrew.TABLE4_LEADSCREW[kind]
                assert line["paper"] == paper["identified model"][key]
                assert line["paper, experimental"] == \
                    npid_leadscrew.TABLE4_LEADSCREW[kind]["experimental setup"][key]
            # Drive-limited at ±5 V: a 7-inch move rises about as fast as the table can
            # travel 10 % → 90 % of it at full drive, whatever the gains; it settles by 1.5 s
            # and barely overshoots.
            ours = table.loc[f"{kind}, {source}", "labkit"]
            assert ours["rise time (s)"] == pytest.approx(full_drive_rise, rel=0.05)
            assert 1.0 < ours["settling time (s)"] < 1.5
            assert ours["overshoot (%)"] < 2.0
    claim = table.loc[("sequence of references", "NPID faster than PID (%)")]
    assert claim["paper"] == npid_leadscrew.NPID_FASTER_PERCENT == 40.0
    assert abs(claim["labkit"]) < 5  # notebook 07: under 1 % on this drive-limited plant
    seq = pd.read_csv(built[0] / "npid_sequence.csv").set_index("move")
    assert seq.loc["mean", "NPID faster (%)"] == pytest.approx(claim["labkit"], abs=1e-6)
    assert list(seq.index) == ["0 → 3 in", "3 → 7 in", "7 → 2 in", "2 → 5 in", "mean"]


def _full_drive_rise(move: float) -> float:
    """Time (s) the lead-screw table takes from 10 % to 90 % of ``move`` inches at +5 V."""
    servo = LeadScrewServo()
    t = np.arange(0, 3.0, 1e-4)
    run = servo.as_motor().simulate(t, np.full(t.size, 5.0))
    x = run.theta * servo.screw_ratio / INCH
    return float(np.interp(0.9 * move, x, t) - np.interp(0.1 * move, x, t))


def test_imc_tables_show_the_papers_friction_result(built):
    a = built[0]
    pre = _comparison(a, "imc_prerolling_paper")
    name = "time to overcome friction: settling to 5 % (s)"
    assert pre.loc[("PID alone", name), "paper"] == slide_imc.PREROLLING_PID_SECONDS == 0.8
    pid, imc = pre.loc[("PID alone", name), "labkit"], pre.loc[("PID + IMC", name), "labkit"]
    assert 0.4 < pid < 1.2  # notebook 08: 0.68 s, the paper "about 0.8 s"
    assert imc < pid / 3  # IMC "almost at once"
    friction = pd.read_csv(a / "imc_friction.csv").set_index("controller")
    assert np.isfinite(friction).all().all()
    load = "load: recovery to ±20 µrad (s)"
    assert friction.loc["PID + IMC", load] < friction.loc["PID alone", load] / 2
    assert friction.loc["PID + IMC", "load: final torque estimate (N·m)"] == pytest.approx(
        0.05, rel=0.1)  # the estimate converges on the 0.05 N·m load


def test_a_build_after_the_projector_style_gives_the_same_bytes(tmp_path):
    """A lecture's demos (use_style("projector")) then the report, in one process: the
    report's figures are drawn in its own style, figure() included."""
    from labkit.plots import figure, style_context, use_style

    item = ["dataset_pmdc_step"]                      # a figure, quickly
    plain = {p.name: p.read_bytes() for p in build(tmp_path / "a", only=item)}
    try:
        use_style("projector")
        after = {p.name: p.read_bytes() for p in build(tmp_path / "b", only=item)}
        projector_size = figure()[0].axes[0].xaxis.label.get_fontsize()
    finally:
        use_style("report")
    assert after == plain
    with style_context("projector"):                  # and the block's style ends with it
        assert figure()[0].axes[0].xaxis.label.get_fontsize() == projector_size
    assert figure()[0].axes[0].xaxis.label.get_fontsize() < projector_size
    with pytest.raises(ValueError, match="style_context: the styles are"):
        with style_context("neon"):
            pass


def test_only_builds_a_subset(tmp_path):
    files = build(tmp_path, only=["table_iv_sedc"])
    assert sorted(p.name for p in files) == ["README.md", "table_iv_sedc.csv", "table_iv_sedc.md"]
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(p.name for p in files)
    with pytest.raises(ValueError, match="no report item"):
        build(tmp_path, only=["no_such_item"])


def test_cli_prints_the_files_it_wrote(tmp_path, capsys):
    out = tmp_path / "rep"
    assert main(["report", "--out", str(out), "--only", "eq6_vs_eq8", "dataset_pmdc_step"]) == 0
    printed = capsys.readouterr().out.split()
    files = [Path(p) if Path(p).is_absolute() else out / p for p in printed]
    assert files and all(f.is_file() and f.resolve().is_relative_to(out.resolve())
                         for f in files), printed
    assert {p.rsplit("/", 1)[-1] for p in printed} == {
        "eq6_vs_eq8.csv", "eq6_vs_eq8.md", "dataset_pmdc_step.png", "dataset_pmdc_step.svg",
        "README.md"}


def test_cli_unknown_item_is_one_line_and_status_1(tmp_path, capsys):
    assert main(["report", "--out", str(tmp_path), "--only", "nope"]) == 1
    err = capsys.readouterr().err
    assert err.startswith("labkit report: no report item") and err.count("\n") == 1


def test_markdown_table_writer():
    table = pd.DataFrame({"x": [1.23456, float("nan")], "name": ["a|b", "c"]},
                         index=pd.Index(["r1", "r2"], name="row"))
    assert markdown_table(table).splitlines() == [
        "| row | x | name |", "|---|---|---|", "| r1 | 1.235 | a\\|b |", "| r2 | — | c |"]
