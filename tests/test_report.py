"""``labkit report`` / ``make report``: deterministic figures and tables, with a README."""

from __future__ import annotations

import pandas as pd
import pytest

from labkit.cli import main
from labkit.report import ITEMS, build, markdown_table


@pytest.fixture(scope="module")
def twice(tmp_path_factory):
    a, b = tmp_path_factory.mktemp("a"), tmp_path_factory.mktemp("b")
    return a, build(a), b, build(b)


def test_two_builds_give_the_same_files_byte_for_byte(twice):
    a, files_a, b, files_b = twice
    names = [p.relative_to(a) for p in files_a]
    assert names == [p.relative_to(b) for p in files_b]
    assert sorted(p.name for p in a.iterdir()) == sorted(str(n) for n in names)
    for name in names:
        assert (a / name).read_bytes() == (b / name).read_bytes(), name
    kinds = {p.suffix for p in files_a}
    assert kinds == {".png", ".svg", ".csv", ".md"}


def test_readme_lists_every_file_and_its_notebook(twice):
    a, files, _, _ = twice
    readme = (a / "README.md").read_text()
    for path in files:
        if path.name != "README.md":
            assert f"`{path.name}`" in readme
    for item in ITEMS:
        assert item.notebook in readme and item.description in readme


def test_table_iv_csv_has_paper_and_labkit_values(twice):
    a, _, _, _ = twice
    table = pd.read_csv(a / "table_iv_sedc.csv").set_index(["row", "quantity"])
    assert {"paper", "labkit"} <= set(table.columns)
    rise = table.loc[("tuned", "rise time (s)")]
    assert rise["paper"] == 0.0663
    assert rise["labkit"] == pytest.approx(0.0663, rel=0.03)
    assert table.loc[("conventional", "overshoot (%)"), "paper"] == 59.2


def test_identification_tables_match_the_papers_story(twice):
    a, _, _, _ = twice
    eq = pd.read_csv(a / "eq6_vs_eq8.csv").set_index("coefficient")
    assert eq.loc["a1", "labkit"] == pytest.approx(11, rel=0.02)
    assert eq.loc["a0", "labkit"] == pytest.approx(1010, rel=0.02)
    t2 = pd.read_csv(a / "leadscrew_table2.csv").set_index("model")
    assert t2.loc["second-order model", "paper MSE"] == 0.1973
    ours = t2["labkit MSE (in/s)²"]
    assert ours["nonlinear ARX model"] < ours["second-order model"]  # NARX wins, as in the paper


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
    assert printed and all((out / p).exists() or p.startswith(str(out)) for p in printed)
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
