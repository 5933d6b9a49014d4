"""The shipped recordings in data/ and the EMPS benchmark loader.

The shipped files are promised to be regenerable byte for byte from labkit.rig.recipes; the EMPS
tests read the local copy in ../shared/datasets/emps (beside the repository) and skip when it
is absent.
"""

from __future__ import annotations

import importlib.util
import urllib.error
from pathlib import Path

import numpy as np
import pytest

from labkit import data as labdata
from labkit.data import EMPS_URL, load
from labkit.data import _public as public_data
from labkit.errors import DatasetError
from labkit.rig.recipes import RECIPES

ROOT = Path(__file__).resolve().parents[2]
DATA = ROOT / "data"
EMPS = ROOT.parent / "shared" / "datasets" / "emps"
SHIPPED = sorted(p.stem for p in DATA.glob("*.csv"))
EMPS_SAMPLES = 24841


# ------------------------------------------------------------------ shipped files
def test_every_shipped_file_has_a_recipe_and_back():
    assert SHIPPED, f"no recordings in {DATA}"
    assert sorted(RECIPES) == SHIPPED


@pytest.mark.parametrize("name", sorted(RECIPES))
def test_recipe_regenerates_file_byte_for_byte(name, tmp_path):
    made = RECIPES[name]().save(tmp_path / f"{name}.csv")
    shipped = DATA / f"{name}.csv"
    new, old = made.read_bytes(), shipped.read_bytes()
    if new != old:
        a, b = new.splitlines(), old.splitlines()
        first = next((k for k, (x, y) in enumerate(zip(a, b, strict=False)) if x != y),
                     min(len(a), len(b)))
        pytest.fail(f"{shipped} differs from labkit.rig.recipes.{name}() at line {first + 1} "
                    f"({len(b)} vs {len(a)} lines); run `python data/generate.py {name}` "
                    "if the change is intended")


def test_generate_script_writes_into_its_folder(tmp_path, monkeypatch, capsys):
    spec = importlib.util.spec_from_file_location("labkit_data_generate", DATA / "generate.py")
    generate = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(generate)
    monkeypatch.setattr(generate, "HERE", tmp_path)
    assert generate.main(["datadriven_pmdc_id"]) == 0
    made = tmp_path / "datadriven_pmdc_id.csv"
    assert made.read_bytes() == (DATA / "datadriven_pmdc_id.csv").read_bytes()
    assert generate.main(["no_such_recipe"]) == 2
    assert "no_such_recipe" in capsys.readouterr().out


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_file_loads_with_provenance_and_units(name):
    d = load(name)
    assert len(d) >= 100
    for attr in ("source", "how", "description"):
        assert str(getattr(d, attr)).strip(), f"{name}: empty {attr}"
    assert d.name == name
    assert set(d.units) == set(d.columns()), f"{name}: every column has a unit"
    assert d.units["t"] == "s"
    assert d.rig, f"{name}: rig settings recorded"
    np.testing.assert_allclose(np.diff(d.t), d.sample_time, rtol=1e-3)
    assert load(DATA / f"{name}.csv").name == name, "by name and by path are the same file"


def test_readme_mentions_every_dataset():
    text = (DATA / "README.md").read_text(encoding="utf-8")
    missing = [n for n in SHIPPED + ["emps", "emps_pulses"] if f"`{n}`" not in text
               and f'"{n}"' not in text]
    assert not missing, f"data/README.md does not mention {missing}"


def test_recipes_are_seeded():
    a, b = RECIPES["datadriven_pmdc_id"](), RECIPES["datadriven_pmdc_id"]()
    np.testing.assert_array_equal(a.y, b.y)
    c = RECIPES["datadriven_pmdc_id"](seed=4)
    assert not np.array_equal(a.u, c.u)


# -------------------------------------------------------------------------- EMPS
def _emps_folder() -> Path:
    if not all((EMPS / f).is_file() for f in ("DATA_EMPS.mat", "DATA_EMPS_PULSES.mat")):
        pytest.skip(f"EMPS benchmark copy not found at {EMPS}")
    return EMPS


@pytest.mark.parametrize("name, part", [("emps", "estimation"), ("emps_pulses", "validation")])
def test_emps_loads(name, part):
    d = load(name, folder=_emps_folder())
    assert len(d) == EMPS_SAMPLES
    assert d.sample_time == pytest.approx(1e-3, rel=1e-9)
    np.testing.assert_allclose(np.diff(d.t), 1e-3, rtol=1e-6)
    assert {k: d.units[k] for k in "tuyr"} == {"t": "s", "u": "V", "y": "m", "r": "m"}
    assert d.r is not None and d.r.shape == d.y.shape
    assert d.rig["gtau_N_per_V"] == pytest.approx(35.15, abs=0.01)
    assert d.rig["kp"] > 0 and d.rig["kv"] > 0
    assert d.name == f"emps_{part}"
    assert "Janot" in d.source
    # qm follows qg: a position loop, so the positions stay within centimetres of each other
    assert np.max(np.abs(d.y - d.r)) < 0.05
    assert 0.05 < np.ptp(d.y) < 1.0, "an axis with a travel of some tenths of a metre"


def test_emps_validation_has_pulses_column():
    folder = _emps_folder()
    est, val = load("emps", folder=folder), load("emps_pulses", folder=folder)
    assert "pulses" not in est.extra
    assert val.extra["pulses"].shape == (EMPS_SAMPLES,)
    assert val.units["pulses"] == "N"
    assert np.ptp(val.extra["pulses"]) > 0


def test_emps_round_trips_through_the_format(tmp_path):
    d = load("emps_pulses", folder=_emps_folder())
    back = load(d.save(tmp_path / "emps.csv"))
    assert len(back) == EMPS_SAMPLES and back.units == d.units
    np.testing.assert_allclose(back.y, d.y, rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(back.extra["pulses"], d.extra["pulses"], rtol=1e-9, atol=1e-12)


@pytest.fixture
def no_emps_anywhere(tmp_path, monkeypatch):
    """No copy in $LABKIT_EMPS, data/emps or the cache: only a download could help."""
    data_dir, cache = tmp_path / "data", tmp_path / "cache"
    data_dir.mkdir()
    cache.mkdir()
    monkeypatch.delenv("LABKIT_EMPS", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(cache))
    monkeypatch.setenv("LABKIT_DATA", str(data_dir))
    monkeypatch.setattr(labdata, "DATA_DIR", data_dir)
    monkeypatch.setattr(public_data, "DATA_DIR", data_dir)
    return tmp_path


def test_emps_download_failure_says_what_to_do(no_emps_anywhere, monkeypatch):
    calls = []

    def offline(url, *args, **kwargs):
        calls.append(url)
        raise urllib.error.URLError("network unreachable (test)")

    monkeypatch.setattr(public_data.urllib.request, "urlopen", offline)
    with pytest.raises(DatasetError) as info:
        load("emps")
    message = str(info.value)
    assert calls == [EMPS_URL]
    assert EMPS_URL in message
    assert "DATA_EMPS.mat" in message and "network unreachable" in message
    assert str(no_emps_anywhere / "cache" / "labkit" / "emps") in message, "names the cache"
    assert "folder=" in message and "LABKIT_EMPS" in message


def test_emps_without_download_does_not_touch_the_network(no_emps_anywhere, monkeypatch):
    def forbidden(*args, **kwargs):
        raise AssertionError("download=False must not download")

    monkeypatch.setattr(public_data.urllib.request, "urlopen", forbidden)
    with pytest.raises(DatasetError, match="no copy of the EMPS benchmark"):
        public_data.load_emps(download=False)


def test_emps_folder_missing_one_file(no_emps_anywhere, monkeypatch):
    folder = no_emps_anywhere / "partial"
    folder.mkdir()
    (folder / "DATA_EMPS.mat").write_bytes(b"")
    monkeypatch.setattr(public_data.urllib.request, "urlopen",
                        lambda *a, **k: pytest.fail("must not download"))
    with pytest.raises(DatasetError) as info:
        load("emps", folder=folder)
    assert "DATA_EMPS_PULSES.mat" in str(info.value)
    assert "DATA_EMPS.mat," not in str(info.value), "only the missing file is named"
    assert info.value.path == folder


@pytest.mark.parametrize("content", [b"version https://git-lfs.github.com/spec/v1\n",
                                     b"x" * 300], ids=["truncated", "garbage"])
def test_emps_unreadable_mat_file(no_emps_anywhere, content):
    folder = no_emps_anywhere / "broken"
    folder.mkdir()
    for name in ("DATA_EMPS.mat", "DATA_EMPS_PULSES.mat"):
        (folder / name).write_bytes(content)
    with pytest.raises(DatasetError) as info:
        load("emps", folder=folder)
    assert info.value.path == folder / "DATA_EMPS.mat"
    assert "not a readable MATLAB file" in str(info.value)


def test_emps_mat_file_without_the_variables(no_emps_anywhere):
    if not (EMPS / "DATA_EMPS.mat").is_file():
        pytest.skip(f"EMPS benchmark copy not found at {EMPS}")
    folder = no_emps_anywhere / "cut"
    folder.mkdir()
    head = (EMPS / "DATA_EMPS.mat").read_bytes()[:128]  # a valid header and nothing else
    for name in ("DATA_EMPS.mat", "DATA_EMPS_PULSES.mat"):
        (folder / name).write_bytes(head)
    with pytest.raises(DatasetError, match=r"missing EMPS variable\(s\) t, vir, qm, qg"):
        load("emps", folder=folder)


def test_emps_bad_part():
    with pytest.raises(ValueError, match="estimation"):
        public_data.load_emps("training")
