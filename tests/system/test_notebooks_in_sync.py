"""Every notebook matches its plain-Python source and stores only checked outputs."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tools"))
import nbbuild  # noqa: E402

SOURCES = sorted((ROOT / "tools" / "notebooks").glob("*.py"))
NOTEBOOK_DIRS = ("notebooks", "exercises", "solutions")


def test_there_are_notebook_sources():
    assert SOURCES, "tools/notebooks/ has no notebook sources"


@pytest.mark.parametrize("source", SOURCES, ids=lambda p: p.stem)
def test_notebook_matches_its_source(source):
    target = ROOT / "notebooks" / (source.stem + ".ipynb")
    assert target.exists(), f"{target.name} missing: run tools/nbbuild.py {source.name}"
    expected = [(c.cell_type, c.source) for c in nbbuild.parse(source.read_text())]
    cells = json.loads(target.read_text())["cells"]
    actual = [(c["cell_type"], "".join(c["source"])) for c in cells]
    assert actual == expected, f"{target.name} is out of date: run tools/nbbuild.py {source.name}"


def _committed_notebooks():
    for d in NOTEBOOK_DIRS:
        yield from sorted((ROOT / d).glob("*.ipynb"))


@pytest.mark.parametrize("path", list(_committed_notebooks()), ids=lambda p: p.name)
def test_only_checked_cells_store_outputs(path):
    for i, cell in enumerate(json.loads(path.read_text())["cells"]):
        if cell["cell_type"] != "code" or not cell.get("outputs"):
            continue
        source = "".join(cell["source"])
        assert "NBVAL_CHECK_OUTPUT" in source, f"{path.name} cell {i} stores unchecked outputs"
        for out in cell["outputs"]:
            assert "image/png" not in out.get("data", {}), f"{path.name} cell {i} stores a PNG"
