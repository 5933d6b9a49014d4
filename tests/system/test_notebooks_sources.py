"""The teaching sequence on other sources than the shipped recordings (``make test-sources``).

nbval checks every notebook's stored outputs with ``SOURCE = "recorded"`` (``make test``).
Here each notebook runs again with ``LABKIT_SOURCE`` set: on the virtual rig (every experiment
in real time over its pty, so different noise and timing from the recordings) and, for
notebook 02, on a folder of recordings made by ``labkit rig record``. The numbers differ from
the stored ones, so outputs are not compared; what must hold is that every cell runs and
every conclusion a notebook asserts (``assert`` in its cells) still holds.
"""

from __future__ import annotations

import os
from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient
from nbclient.exceptions import CellExecutionError

from labkit.cli import main

ROOT = Path(__file__).resolve().parents[2]
NOTEBOOKS = sorted((ROOT / "notebooks").glob("[0-9][0-9]*_*.ipynb"))

pytestmark = pytest.mark.sources


def _run(path: Path, source: str, monkeypatch, tmp_path) -> nbformat.NotebookNode:
    """Execute a notebook with LABKIT_SOURCE=source; fail naming the cell that raised."""
    monkeypatch.setenv("LABKIT_SOURCE", source)
    monkeypatch.setenv("MPLBACKEND", "Agg")
    nb = nbformat.read(path, as_version=4)
    client = NotebookClient(nb, timeout=600, kernel_name="python3",
                            resources={"metadata": {"path": str(tmp_path)}})
    try:
        client.execute()
    except CellExecutionError as exc:
        pytest.fail(f"{path.name} with LABKIT_SOURCE={source}: {exc}", pytrace=False)
    return nb


def _printed(nb) -> str:
    out = []
    for cell in nb.cells:
        for o in cell.get("outputs", []):
            out.append(o.get("text", "") if o.get("output_type") == "stream" else
                       str(o.get("data", {}).get("text/plain", "")))
    return "\n".join(out)


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_every_notebook_runs_on_the_virtual_rig(path, monkeypatch, tmp_path):
    nb = _run(path, "virtual", monkeypatch, tmp_path)
    if path.stem[:2] in ("02", "04", "09"):  # these show their source
        assert "RigSource('virtual'" in _printed(nb)


def test_notebook_02_runs_on_a_folder_recorded_by_labkit_rig_record(monkeypatch, tmp_path,
                                                                     capsys):
    """A student's own recordings: `labkit rig record prbs` with its defaults (the standard
    experiment) into a folder, then notebook 02 with that folder as its source."""
    folder = tmp_path / "my_recordings"
    assert main(["rig", "record", "prbs", "--port", "virtual",
                 "--out", str(folder / "prbs.csv")]) == 0
    assert "wrote" in capsys.readouterr().out
    nb = _run(ROOT / "notebooks" / "02_first_principles_vs_data.ipynb", os.fspath(folder),
              monkeypatch, tmp_path)
    printed = _printed(nb)
    assert f"RecordedSource({str(folder)!r})" in printed
    ranking = printed.split("validation fit, best to worst: ")[1].split("\n")[0]
    assert ranking.startswith(("Hammerstein–Wiener", "NARX degree 3")), ranking
    assert "no rig runs: this source holds recordings only" in printed
