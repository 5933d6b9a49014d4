"""The firmware core's host tests (``make -C firmware test``, and ``sanitize`` under
ASan/UBSan), the freshness of the vectors it is tested against, and the sketch build."""

from __future__ import annotations

import importlib.util
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

FIRMWARE = Path(__file__).resolve().parents[2] / "firmware"
TEST_DIR = FIRMWARE / "test"


def _load(name: str):
    spec = importlib.util.spec_from_file_location(name, TEST_DIR / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


def test_make_firmware_test_passes(tmp_path):
    missing = [tool for tool in ("make", "g++") if shutil.which(tool) is None]
    if missing:
        pytest.skip(f"firmware host tests need {' and '.join(missing)} (not found on PATH)")
    # Build out of tree so a test run never leaves objects in firmware/.
    proc = subprocess.run(["make", "-C", str(FIRMWARE), "test", f"BUILD={tmp_path}"],
                          capture_output=True, text=True, timeout=120)
    out = proc.stdout + proc.stderr
    assert proc.returncode == 0, out
    assert "ALL TESTS PASSED" in proc.stdout, out
    assert "bit-for-bit in double" in proc.stdout, out
    assert "state feedback: 8 cases, 2400 samples bit-for-bit in double" in proc.stdout, out


def test_pid_vectors_are_up_to_date(tmp_path):
    gen = _load("make_pid_vectors")
    gen.main(["make_pid_vectors.py", str(tmp_path)])
    for rel in ("vectors/pid.json", "pid_vectors.h"):
        fresh = (tmp_path / rel).read_text()
        committed = (TEST_DIR / rel).read_text()
        assert fresh == committed, (
            f"firmware/test/{rel} is stale relative to labkit.controllers: run "
            f"'.venv/bin/python firmware/test/make_pid_vectors.py' (or make -C firmware vectors)")


def test_the_core_is_clean_under_address_and_undefined_behaviour_sanitizers(tmp_path):
    """``make -C firmware sanitize``: the same host tests under ASan and UBSan."""
    if shutil.which("make") is None or shutil.which("g++") is None:
        pytest.skip("the sanitizer build needs make and g++")
    proc = subprocess.run(["make", "-C", str(FIRMWARE), "sanitize", f"BUILD={tmp_path}"],
                          capture_output=True, text=True, timeout=180)
    out = proc.stdout + proc.stderr
    if proc.returncode != 0 and "cannot find" in out and "asan" in out:
        pytest.skip(f"this g++ has no sanitizer runtime: {out[-300:]}")
    assert proc.returncode == 0, out
    assert "ALL TESTS PASSED" in proc.stdout, out
    assert "runtime error" not in out and "AddressSanitizer" not in out, out


def test_relay_vectors_are_up_to_date(tmp_path):
    gen = _load("make_relay_vectors")
    gen.main(["make_relay_vectors.py", str(tmp_path)])
    for rel in ("vectors/relay.json", "relay_vectors.h"):
        assert (tmp_path / rel).read_text() == (TEST_DIR / rel).read_text(), (
            f"firmware/test/{rel} is stale relative to labkit.rig.virtual.RelayLaw: run "
            "'.venv/bin/python firmware/test/make_relay_vectors.py' (or make -C firmware "
            "vectors)")



def test_state_feedback_vectors_are_up_to_date(tmp_path):
    gen = _load("make_state_feedback_vectors")
    gen.main(["make_state_feedback_vectors.py", str(tmp_path)])
    for rel in ("vectors/state_feedback.json", "state_feedback_vectors.h"):
        assert (tmp_path / rel).read_text() == (TEST_DIR / rel).read_text(), (
            f"firmware/test/{rel} is stale relative to labkit.controllers.StateFeedbackLaw: "
            "run '.venv/bin/python firmware/test/make_state_feedback_vectors.py' (or make -C "
            "firmware vectors)")


def test_sweep_vectors_are_up_to_date(tmp_path):
    gen = _load("make_sweep_vectors")
    gen.main(["make_sweep_vectors.py", str(tmp_path)])
    for rel in ("vectors/sweep.json", "sweep_vectors.h"):
        assert (tmp_path / rel).read_text() == (TEST_DIR / rel).read_text(), (
            f"firmware/test/{rel} is stale relative to labkit.rig.sweep: run "
            "'.venv/bin/python firmware/test/make_sweep_vectors.py' (or make -C firmware "
            "vectors)")


def test_protocol_header_is_up_to_date(tmp_path):
    if not (TEST_DIR / "vectors" / "protocol.json").exists():
        pytest.skip("firmware/test/vectors/protocol.json not written yet")
    gen = _load("make_protocol_header")
    gen.main(["make_protocol_header.py", str(tmp_path)])
    assert (tmp_path / "protocol_vectors.h").read_text() == \
        (TEST_DIR / "protocol_vectors.h").read_text(), (
        "firmware/test/protocol_vectors.h is stale relative to vectors/protocol.json: run "
        "'python3 firmware/test/make_protocol_header.py' (or make -C firmware vectors)")


def test_the_arduino_sketch_compiles_for_uno_and_mega(tmp_path):
    """The thin adapter and the core build with Debian's AVR toolchain (installed by .ci/run)."""
    if shutil.which("avr-g++") is None or not Path(
            "/usr/share/arduino/hardware/arduino/avr/cores/arduino").is_dir():
        pytest.skip("AVR toolchain (gcc-avr, avr-libc, arduino-core-avr) not installed")
    firmware = Path(__file__).resolve().parents[2] / "firmware"
    out = subprocess.run(["make", "-C", str(firmware), "sketch", f"BUILD={tmp_path}"],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stdout + out.stderr
    for board in ("uno", "mega"):
        assert f"labkit_rig for the {board}" in out.stdout
    # The Uno's 2 KB of RAM is the tight one: stay well inside it.
    data = [line for line in out.stdout.splitlines() if line.startswith("Data:")][0]
    assert float(data.split("(")[1].split("%")[0]) < 50.0, data
