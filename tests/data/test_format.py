"""Tests of labkit.data: the on-disk format, its located errors, Dataset, DatasetWriter, load."""

from __future__ import annotations

import json

import numpy as np
import pytest

from labkit.data import Dataset, DatasetWriter, load
from labkit.errors import DatasetError

UNITS = '# units: {"t": "s", "u": "V", "y": "rad/s"}\n'
HEAD = "# labkit-dataset: 1\n" + UNITS  # file lines 1-2; the column header is line 3
ROWS = "0,0,0\n0.1,1,2\n0.2,1,3\n0.3,1,4\n"  # lines 4-7 after a 3-line head


def _write(tmp_path, text: str | bytes, name: str = "run.csv"):
    path = tmp_path / name
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text, encoding="utf-8")
    return path


def _error(tmp_path, text, name: str = "run.csv") -> DatasetError:
    path = _write(tmp_path, text, name)
    with pytest.raises(DatasetError) as info:
        load(path)
    err = info.value
    assert err.path == path, "the error names the file"
    assert str(path) in str(err)
    return err


def _table(times, extra_head: str = "") -> str:
    return HEAD + extra_head + "t,u,y\n" + "".join(f"{t},1,2\n" for t in times)


def _dataset(n: int = 10, dt: float = 0.01, **kw) -> Dataset:
    t = np.arange(n) * dt
    return Dataset(t=t, u=np.sin(t), y=np.cos(t), **kw)


# ------------------------------------------------------------------ a good file
def test_minimal_file_loads_with_its_values(tmp_path):
    d = load(_write(tmp_path, HEAD + "t,u,y\n" + ROWS))
    np.testing.assert_array_equal(d.t, [0, 0.1, 0.2, 0.3])
    np.testing.assert_array_equal(d.u, [0, 1, 1, 1])
    np.testing.assert_array_equal(d.y, [0, 2, 3, 4])
    assert d.r is None and d.extra == {}
    assert d.name == "run", "a file without a name is named after itself"
    assert d.sample_time == pytest.approx(0.1)
    assert len(d) == 4


def test_trailing_blank_lines_and_crlf_are_accepted(tmp_path):
    d = load(_write(tmp_path, (HEAD + "t,u,y\n" + ROWS + "\n\n").replace("\n", "\r\n")))
    assert len(d) == 4


# ------------------------------------------------------------- malformed files
def test_empty_file(tmp_path):
    err = _error(tmp_path, "")
    assert "empty" in err.reason


def test_only_whitespace(tmp_path):
    err = _error(tmp_path, "  \n\t\n   \n")
    assert "empty" in err.reason


def test_no_format_header(tmp_path):
    err = _error(tmp_path, UNITS + "t,u,y\n" + ROWS)
    assert err.line == 1
    assert "labkit-dataset" in err.reason


def test_plain_csv_is_not_a_labkit_dataset(tmp_path):
    err = _error(tmp_path, "t,u,y\n" + ROWS)
    assert err.line == 1
    assert "labkit-dataset" in err.reason


def test_unsupported_version(tmp_path):
    err = _error(tmp_path, "# labkit-dataset: 2\n" + UNITS + "t,u,y\n" + ROWS)
    assert err.line == 1
    assert "version 2" in err.reason and "not supported" in err.reason


def test_metadata_line_not_key_value(tmp_path):
    err = _error(tmp_path, HEAD + "# just a remark\nt,u,y\n" + ROWS)
    assert err.line == 3
    assert "key: value" in err.reason and "just a remark" in err.reason


def test_metadata_value_not_json(tmp_path):
    err = _error(tmp_path, HEAD + '# description: "ok"\n# name: pmdc step\nt,u,y\n' + ROWS)
    assert err.line == 4
    assert "'name'" in err.reason and "JSON" in err.reason


@pytest.mark.parametrize("after", ["", "\n", "\n0,0,0\n"])
def test_no_column_header_after_metadata(tmp_path, after):
    err = _error(tmp_path, HEAD + after)
    assert err.line == 3
    assert "no column header" in err.reason


def test_data_where_the_column_header_should_be(tmp_path):
    err = _error(tmp_path, HEAD + ROWS)
    assert err.line == 3
    assert "no column header" in err.reason and "0,0,0" in err.reason


def test_header_but_no_rows(tmp_path):
    err = _error(tmp_path, HEAD + "t,u,y\n")
    assert err.line == 3
    assert "no samples" in err.reason


@pytest.mark.parametrize("header, missing", [("t,u", "y"), ("t,y", "u"), ("u,y", "t")])
def test_missing_required_column(tmp_path, header, missing):
    rows = "".join(",".join([str(k / 10)] * len(header.split(","))) + "\n" for k in range(3))
    err = _error(tmp_path, HEAD + header + "\n" + rows)
    assert err.line == 3
    assert f"missing required column(s) {missing}" in err.reason


@pytest.mark.parametrize("declare_unit", [False, True])
def test_misnamed_time_column_names_what_was_found(tmp_path, declare_unit):
    head = HEAD.replace('"t": "s"', '"time": "s"') if declare_unit else HEAD
    err = _error(tmp_path, head + "time,u,y\n" + ROWS)
    assert err.line == 3
    assert "missing required column(s) t" in err.reason
    assert "'time'" in err.reason


def test_first_column_must_be_time(tmp_path):
    err = _error(tmp_path, HEAD + "u,t,y\n0,0,0\n1,0.1,0\n1,0.2,0\n")
    assert err.line == 3
    assert "first column must be 't'" in err.reason and "'u'" in err.reason


def test_duplicated_column(tmp_path):
    err = _error(tmp_path, HEAD + "t,u,y,u\n0,0,0,0\n0.1,1,1,1\n")
    assert err.line == 3
    assert "'u' appears twice" in err.reason


def test_column_without_a_name(tmp_path):
    err = _error(tmp_path, HEAD + "t,u,,y\n0,0,0,0\n0.1,1,1,1\n")
    assert err.line == 3
    assert "no name" in err.reason


@pytest.mark.parametrize("line", [4, 6, 7])
def test_row_with_too_many_values(tmp_path, line):
    rows = ROWS.splitlines()
    rows[line - 4] += ",9"
    err = _error(tmp_path, HEAD + "t,u,y\n" + "\n".join(rows) + "\n")
    assert err.line == line
    assert "4 values" in err.reason and "3 columns" in err.reason


def test_row_with_too_few_values(tmp_path):
    err = _error(tmp_path, HEAD + "t,u,y\n0,0,0\n0.1,1,2\n0.2,1\n0.3,1,4\n")
    assert err.line == 6
    assert "2 values" in err.reason and "3 columns" in err.reason


def test_row_with_too_few_values_among_missing_samples(tmp_path):
    """A short line gets NaN from the CSV parser, like a missing sample: where a column holds
    NaN the commas are counted, so the short line is still named."""
    err = _error(tmp_path, HEAD + "t,u,y\n0,0,0\n0.1,nan,2\n0.2,1\n0.3,1,4\n")
    assert err.line == 6 and "2 values" in err.reason


def test_a_short_line_and_a_long_one_do_not_cancel(tmp_path):
    err = _error(tmp_path, HEAD + "t,u,y\n0,0,0\n0.1,1\n0.2,1,3,9\n0.3,1,4\n")
    assert err.line == 5 and "2 values" in err.reason


def test_byte_order_mark_and_a_long_blank_tail_are_accepted(tmp_path):
    """Excel's byte-order mark, CRLF, and more blank space after the table than one block of
    the backwards read (4 KiB)."""
    text = ("\ufeff" + HEAD + "t,u,y\n" + ROWS).replace("\n", "\r\n") + " \r\n\t" * 3000
    d = load(_write(tmp_path, text))
    assert len(d) == 4 and d.y[-1] == 4.0 and d.units["y"] == "rad/s"


def test_the_fast_path_gives_what_the_line_by_line_path_gives(tmp_path, monkeypatch):
    """The checked path gives what the line-by-line path gives, for a file with missing
    samples, spaces after commas and a blank tail (both are compared on the same file)."""
    from labkit.data import _format
    rows = "".join(f"{k / 100}, {np.nan if k % 7 == 3 else k}, {k * 0.5}\n" for k in range(300))
    path = _write(tmp_path, HEAD + "t,u,y\n" + rows + "\n \n")
    fast = load(path)
    monkeypatch.setattr(_format, "_parse_table_fast", lambda *args: None)
    slow = load(path)
    for column in ("t", "u", "y"):
        np.testing.assert_array_equal(getattr(fast, column), getattr(slow, column))
    assert np.isnan(fast.u).sum() == 43


def test_empty_cell(tmp_path):
    err = _error(tmp_path, HEAD + "t,u,y\n0,0,0\n0.1,,2\n0.2,1,3\n")
    assert (err.line, err.column) == (5, "u")
    assert "empty" in err.reason


def test_non_numeric_cell(tmp_path):
    err = _error(tmp_path, HEAD + "t,u,y\n0,0,0\n0.1,1,2\n0.2,1,abc\n")
    assert (err.line, err.column) == (6, "y")
    assert "'abc'" in err.reason and "not a number" in err.reason


@pytest.mark.parametrize("cell", ["inf", "-inf", "Infinity"])
def test_infinite_cell(tmp_path, cell):
    err = _error(tmp_path, HEAD + f"t,u,y\n0,0,0\n0.1,{cell},2\n0.2,1,3\n")
    assert (err.line, err.column) == (5, "u")
    assert repr(cell) in err.reason and ("finite" in err.reason or "number" in err.reason)


@pytest.mark.parametrize("cell", ["nan", "NaN", "inf"])
def test_time_must_be_a_finite_number(tmp_path, cell):
    err = _error(tmp_path, HEAD + f"t,u,y\n0,0,0\n{cell},1,2\n0.2,1,3\n")
    assert (err.line, err.column) == (5, "t")


# ------------------------------------------------------------- missing samples

def test_nan_marks_a_missing_sample_and_survives_a_round_trip(tmp_path):
    data = load(_write(tmp_path, HEAD + "t,u,y\n0,0,0\n0.1,nan,2\n0.2,1,NaN\n0.3,1,4\n"))
    assert data.missing.tolist() == [False, True, True, False]
    assert np.isnan(data.u[1]) and np.isnan(data.y[2]) and data.sample_time == pytest.approx(0.1)
    again = load(data.save(tmp_path / "again.csv"))
    np.testing.assert_array_equal(again.missing, data.missing)
    np.testing.assert_allclose(again.y, data.y)  # NaN compares equal to NaN here


def test_fill_missing_interpolates_or_holds_and_says_so():
    t = np.arange(6) * 0.01
    data = Dataset(t=t, u=np.ones(6), y=np.array([np.nan, 1, np.nan, np.nan, 4, np.nan]),
                   how="recorded")
    linear = data.fill_missing()
    np.testing.assert_allclose(linear.y, [1, 1, 2, 3, 4, 4])
    np.testing.assert_allclose(data.fill_missing("hold").y, [1, 1, 1, 1, 4, 4])
    assert not linear.missing.any() and linear.how == "recorded; 4 missing samples filled (linear)"
    assert data.fill_missing().u is data.u or np.array_equal(linear.u, data.u)
    assert _dataset().fill_missing() is not None and not _dataset().missing.any()
    with pytest.raises(ValueError, match="'linear' or 'hold'"):
        data.fill_missing("spline")
    with pytest.raises(ValueError, match="no sample to fill from"):
        Dataset(t=t, u=np.ones(6), y=np.full(6, np.nan)).fill_missing()


def test_identification_names_missing_samples_and_the_cure():
    from labkit.identify import arx
    data = _dataset(50)
    data.y[[7, 30]] = np.nan
    with pytest.raises(ValueError, match=r"data.y has 2 missing samples \(NaN, rows 7, 30.*"
                                         r"fill_missing"):
        arx(data, 1, 1, 1)
    arx(data.fill_missing(), 1, 1, 1)


def test_empty_line_in_the_middle(tmp_path):
    err = _error(tmp_path, HEAD + "t,u,y\n0,0,0\n0.1,1,2\n\n0.2,1,3\n0.3,1,4\n")
    assert err.line == 6
    assert "empty" in err.reason and "blank" in err.reason


@pytest.mark.parametrize("times, line", [([0, 0.1, 0.1, 0.2], 6), ([0, 0.1, 0.2, 0.15], 7),
                                         ([0.3, 0.2, 0.1, 0.0], 5)])
def test_time_not_strictly_increasing(tmp_path, times, line):
    err = _error(tmp_path, _table(times))
    assert (err.line, err.column) == (line, "t")
    assert "time must increase" in err.reason


def test_non_uniform_sampling_names_the_first_bad_step(tmp_path):
    # 0.15 s instead of 0.1 s between the 4th and 5th samples: file line 8.
    times = [0, 0.1, 0.2, 0.3, 0.45, 0.55, 0.65, 0.75]
    err = _error(tmp_path, _table(times))
    assert (err.line, err.column) == (8, "t")
    assert "uniform" in err.reason and "0.45" in err.reason


def test_sample_time_disagreeing_with_data(tmp_path):
    err = _error(tmp_path, _table([0, 0.1, 0.2], '# name: "x"\n# sample_time: 0.01\n'))
    assert err.line == 4, "the error points at the sample_time metadata line"
    assert "sample_time" in err.reason and "0.01" in err.reason and "0.1" in err.reason


def test_sample_time_agreeing_with_data_loads(tmp_path):
    d = load(_write(tmp_path, _table([0, 0.1, 0.2], "# sample_time: 0.1\n")))
    assert d.sample_time == pytest.approx(0.1)


def test_unit_missing_for_a_column(tmp_path):
    err = _error(tmp_path, HEAD + "t,u,y,r\n0,0,0,0\n0.1,1,1,1\n")
    assert err.column == "r"
    assert "no unit" in err.reason


def test_units_missing_altogether(tmp_path):
    err = _error(tmp_path, "# labkit-dataset: 1\nt,u,y\n" + ROWS)
    assert "units" in err.reason


def test_time_not_in_seconds(tmp_path):
    err = _error(tmp_path, HEAD.replace('"t": "s"', '"t": "ms"') + "t,u,y\n0,0,0\n1,1,1\n")
    assert err.column == "t"
    assert "seconds" in err.reason and "'ms'" in err.reason


def test_unknown_unit(tmp_path):
    err = _error(tmp_path, HEAD.replace('"V"', '"volts"') + "t,u,y\n" + ROWS)
    assert err.column == "u"
    assert "'volts'" in err.reason and "rad/s" in err.reason, "the message lists known units"


def test_non_utf8_bytes(tmp_path):
    text = (HEAD + '# description: "caf\xe9"\nt,u,y\n' + ROWS).encode("latin-1")
    err = _error(tmp_path, text)
    assert "UTF-8" in err.reason
    assert err.line == 3


def test_error_message_reads_file_line_column_reason(tmp_path):
    err = _error(tmp_path, HEAD + "t,u,y\n0,0,0\n0.1,1,abc\n")
    assert str(err).startswith(f"{err.path}, line 5, column 'y': ")
    assert str(err).endswith(err.reason)
    assert isinstance(err, ValueError)


# ------------------------------------------------------------------ round trip
def _full_dataset() -> Dataset:
    rng = np.random.default_rng(42)
    n = 200
    t = np.round(np.arange(n) * 1e-3, 9)
    return Dataset(
        t=t, u=rng.normal(0, 5, n), y=rng.normal(0, 300, n) * 10.0 ** rng.integers(-6, 6, n),
        r=np.full(n, 123.456789012345), units={"t": "s", "u": "V", "y": "rad/s", "r": "rad/s",
                                               "current": "A"},
        name="round trip", description="µ-test: ±5 V, 1800 rpm", source="pytest",
        how="tests/data/test_format.py::_full_dataset (seed 42)",
        rig={"adc_bits": 10, "sensor": {"kind": "tach", "gain": 1.9}},
        extra={"current": rng.uniform(-1, 1, n)}, meta={"operator": "Ada", "run": 3})


def test_save_load_round_trip(tmp_path):
    d = _full_dataset()
    back = load(d.save(tmp_path / "sub" / "rt.csv"))
    for name, values in d.columns().items():
        np.testing.assert_allclose(back.columns()[name], values, rtol=1e-9, atol=0,
                                   err_msg=name)
    assert list(back.columns()) == list(d.columns())
    assert back.units == d.units
    for attr in ("name", "description", "source", "how", "rig", "meta"):
        assert getattr(back, attr) == getattr(d, attr), attr
    assert back.sample_time == pytest.approx(1e-3, rel=1e-12)


def test_saved_file_follows_the_documented_layout(tmp_path):
    path = _full_dataset().save(tmp_path / "rt.csv")
    lines = path.read_text(encoding="utf-8").splitlines()
    assert lines[0] == "# labkit-dataset: 1"
    head = dict(line[2:].split(": ", 1) for line in lines if line.startswith("#"))
    assert json.loads(head["sample_time"]) == 0.001
    assert json.loads(head["units"])["current"] == "A"
    assert lines[len(head)] == "t,u,y,r,current"
    assert len(lines) == len(head) + 1 + 200


def test_saving_twice_gives_identical_bytes(tmp_path):
    d = _full_dataset()
    a = d.save(tmp_path / "a.csv").read_bytes()
    b = d.save(tmp_path / "b.csv").read_bytes()
    assert a == b
    assert load(tmp_path / "a.csv").save(tmp_path / "c.csv").read_bytes() == a


# ---------------------------------------------------------------- Dataset checks
def test_constructor_mismatched_lengths():
    with pytest.raises(DatasetError) as info:
        Dataset(t=np.arange(5.0), u=np.zeros(5), y=np.zeros(4))
    assert info.value.column == "y" and "4 samples" in str(info.value)


def test_constructor_infinity_names_column_and_sample():
    y = np.zeros(5)
    y[3] = np.inf
    with pytest.raises(DatasetError) as info:
        Dataset(t=np.arange(5.0), u=np.zeros(5), y=y)
    assert info.value.column == "y" and "sample 3" in str(info.value)
    t = np.arange(5.0)
    t[2] = np.nan
    with pytest.raises(DatasetError, match="times must be finite"):
        Dataset(t=t, u=np.zeros(5), y=np.zeros(5))


def test_constructor_two_dimensional():
    with pytest.raises(DatasetError) as info:
        Dataset(t=np.arange(6.0), u=np.zeros((3, 2)), y=np.zeros(6))
    assert info.value.column == "u" and "1-D" in str(info.value)


def test_constructor_extra_column_needs_unit():
    with pytest.raises(DatasetError) as info:
        Dataset(t=np.arange(5.0), u=np.zeros(5), y=np.zeros(5), extra={"i": np.zeros(5)})
    assert info.value.column == "i"


def test_constructor_time_order_and_uniformity():
    with pytest.raises(DatasetError, match="time must increase"):
        Dataset(t=[0.0, 2.0, 1.0, 3.0], u=np.zeros(4), y=np.zeros(4))
    with pytest.raises(DatasetError, match="uniform"):
        Dataset(t=[0.0, 1.0, 2.0, 3.5, 4.5], u=np.zeros(5), y=np.zeros(5))
    with pytest.raises(DatasetError, match="at least 2"):
        Dataset(t=[0.0], u=[0.0], y=[0.0])


@pytest.mark.parametrize("k", [1, 65_535, 65_536, 65_537, 131_072, 199_998])
def test_a_long_recording_is_checked_step_by_step_across_its_chunks(k):
    """The steps' range is worked a 65 536-step chunk at a time: a record of 200 000 samples
    loads, and one bad step anywhere (either side of a chunk's edge, the last) is named."""
    t = np.arange(200_000) * 1e-3
    assert len(Dataset(t=t, u=np.zeros(t.size), y=np.zeros(t.size))) == t.size
    for bad, match in ((t[k - 1], "time must increase"), (t[k] + 4e-4, "uniform")):
        times = t.copy()
        times[k] = bad
        with pytest.raises(DatasetError, match=match):
            Dataset(t=times, u=np.zeros(t.size), y=np.zeros(t.size))


# ---------------------------------------------------------- slicing and splitting
def test_slice_is_contiguous_and_keeps_everything():
    d = _full_dataset()
    part = d[50:80]
    assert len(part) == 30
    np.testing.assert_array_equal(part.t, d.t[50:80])
    np.testing.assert_array_equal(part.r, d.r[50:80])
    np.testing.assert_array_equal(part.extra["current"], d.extra["current"][50:80])
    assert part.units == d.units and part.name == d.name and part.rig == d.rig
    with pytest.raises(TypeError):
        d[::2]
    with pytest.raises(TypeError):
        d[3]
    with pytest.raises(DatasetError, match="fewer than 2"):
        d[10:11]


def test_window_selects_by_time_end_exclusive():
    d = _dataset(n=100, dt=0.01)
    w = d.window(0.2, 0.5)
    assert len(w) == 30
    assert w.t[0] == pytest.approx(0.2) and w.t[-1] == pytest.approx(0.49)


@pytest.mark.parametrize("fraction, sizes", [(0.7, (70, 30)), (0.5, (50, 50)), (0.25, (25, 75))])
def test_split_contiguous(fraction, sizes):
    d = _dataset(n=100)
    first, second = d.split(fraction)
    assert (len(first), len(second)) == sizes
    np.testing.assert_array_equal(np.concatenate([first.t, second.t]), d.t)
    np.testing.assert_array_equal(np.concatenate([first.y, second.y]), d.y)


@pytest.mark.parametrize("fraction", [0.0, 1.0, -0.2, 1.5])
def test_split_bad_fraction(fraction):
    with pytest.raises(ValueError, match="fraction"):
        _dataset().split(fraction)


# ------------------------------------------------------------------- the writer
def _writer_header() -> dict:
    return {"labkit-dataset": 1, "name": "live", "sample_time": 0.001,
            "units": {"t": "s", "u": "V", "y": "rad/s"}, "source": "pytest", "how": "w.write"}


def test_writer_file_is_readable_while_still_open(tmp_path):
    # A recording cut short (crash, unplugged rig): the writer is never closed.
    path = tmp_path / "live.csv"
    writer = DatasetWriter(path, ["t", "u", "y"], _writer_header())
    try:
        for k in range(50):
            writer.write(k * 1e-3, 1.0, 0.5 * k)
        d = load(path)
        assert len(d) == 50 and writer.rows == 50
        np.testing.assert_allclose(d.y, 0.5 * np.arange(50))
        assert d.name == "live"
        writer.write(50e-3, 1.0, 25.0)
        assert len(load(path)) == 51
    finally:
        writer.close()
    writer.close()  # safe twice
    assert len(load(path)) == 51


def test_writer_rows_and_blocks_match_save(tmp_path):
    d = _dataset(n=20)
    saved = d.save(tmp_path / "saved.csv")
    with DatasetWriter(tmp_path / "rows.csv", ["t", "u", "y"], d.header()) as w:
        for k in range(10):
            w.write(d.t[k], d.u[k], d.y[k])
        w.write_block(np.column_stack([d.t[10:], d.u[10:], d.y[10:]]))
    assert (tmp_path / "rows.csv").read_bytes() == saved.read_bytes()


def test_writer_wrong_number_of_values(tmp_path):
    with DatasetWriter(tmp_path / "w.csv", ["t", "u", "y"], _writer_header()) as w:
        with pytest.raises(ValueError, match="expected 3 values"):
            w.write(0.0, 1.0)
        with pytest.raises(ValueError, match="rows of 3 values"):
            w.write_block(np.zeros((4, 2)))      # one column short
        with pytest.raises(ValueError, match="rows of 3 values"):
            w.write_block(np.zeros(3))           # a 1-D array is not a block
        with pytest.raises(ValueError, match="expected 3 values"):
            w.write(0.0, 1.0, 2.0, 3.0)
        assert w.rows == 0
        w.write(0.0, 1.0, 2.0)
        w.write(0.001, 1.0, 2.0)
    assert load(tmp_path / "w.csv").t.size == 2  # the refused blocks wrote nothing


def test_writer_needs_required_columns(tmp_path):
    with pytest.raises(DatasetError, match="missing y"):
        DatasetWriter(tmp_path / "w.csv", ["t", "u"], _writer_header())
