"""The ``labkit`` command: data listing and the rig commands against the virtual rig."""

from __future__ import annotations

from labkit.cli import main
from labkit.data import load


def test_data_list_names_the_shipped_recordings(capsys):
    assert main(["data", "list"]) == 0
    names = capsys.readouterr().out.split()
    assert "pmdc_step" in names and "emps" in names


def test_rig_check_on_the_virtual_rig(capsys):
    assert main(["rig", "check"]) == 0
    out = capsys.readouterr().out
    assert "lost 0, rejected 0" in out and "rig OK" in out


def test_rig_record_writes_a_loadable_dataset(tmp_path, capsys):
    out = tmp_path / "step.csv"
    assert main(["rig", "record", "step", "--out", str(out), "--duration", "0.5"]) == 0
    data = load(out)
    assert len(data) == 501
    assert data.u.max() == 6.0


def test_a_missing_port_is_one_clear_line(capsys):
    assert main(["rig", "check", "--port", "/dev/no-such-rig"]) == 1
    err = capsys.readouterr().err
    assert "/dev/no-such-rig" in err and "Traceback" not in err
