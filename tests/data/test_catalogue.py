"""Tests of labkit.data._catalogue: recordings by name (the shipped ones in data/, the public
benchmarks) or by path, and the list of names."""

from __future__ import annotations

import pytest

from labkit import data as labdata
from labkit.data import _catalogue, list_datasets, load
from labkit.errors import DatasetError
from tests.data.test_format import _dataset


def test_load_unknown_name_lists_known_names():
    with pytest.raises(FileNotFoundError) as info:
        load("no_such_recording")
    message = str(info.value)
    assert "no_such_recording" in message
    assert "pmdc_step" in message and "emps" in message


def test_load_missing_path(tmp_path):
    with pytest.raises(FileNotFoundError):
        load(tmp_path / "absent.csv")


def test_list_datasets_includes_shipped_files_and_emps():
    names = list_datasets()
    shipped = sorted(p.stem for p in labdata.DATA_DIR.glob("*.csv"))
    assert {"pmdc_step", "pmdc_prbs", "datadriven_pmdc_id", "leadscrew_random"} <= set(shipped)
    assert set(shipped) <= set(names)
    assert "emps" in names and "emps_pulses" in names


def test_load_by_name_reads_data_dir(tmp_path, monkeypatch):
    _dataset(name="mine").save(tmp_path / "mine.csv")
    monkeypatch.setattr(_catalogue, "DATA_DIR", tmp_path)
    assert "mine" in list_datasets()
    assert load("mine").name == "mine"


def test_a_path_loads_the_file_as_str_or_path(tmp_path):
    _dataset(n=4, name="mine").save(tmp_path / "mine.csv")
    for where in (tmp_path / "mine.csv", str(tmp_path / "mine.csv")):
        assert load(where).t.size == 4 and load(where).name == "mine"


def test_a_file_that_breaks_the_format_says_which_file(tmp_path):
    (tmp_path / "bad.csv").write_text("t,u,y\n0,0,0\n", encoding="utf-8")
    with pytest.raises(DatasetError, match=r"bad\.csv"):
        load(tmp_path / "bad.csv")


def test_a_benchmark_name_goes_to_its_loader_with_the_keywords(monkeypatch):
    seen = {}

    def loader(**kwargs):
        seen.update(kwargs)
        return "the benchmark"

    monkeypatch.setitem(_catalogue.PUBLIC, "zz_bench", loader)
    assert load("zz_bench", folder="/somewhere") == "the benchmark"
    assert seen == {"folder": "/somewhere"}
    assert list_datasets()[-1] == "zz_bench"            # benchmarks after the shipped files


def test_without_a_data_folder_only_the_benchmarks_are_listed(tmp_path, monkeypatch):
    monkeypatch.setattr(_catalogue, "DATA_DIR", tmp_path / "absent")
    assert list_datasets() == sorted(_catalogue.PUBLIC)
    with pytest.raises(FileNotFoundError, match="no dataset 'pmdc_step': not a file, and not "
                                                "one of emps"):
        load("pmdc_step")
    assert labdata.DATA_DIR.is_dir()                    # the package's own is untouched
