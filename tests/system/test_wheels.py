"""environment.txt installs from wheels alone on the students' platforms (make test-long).

For each platform below and each of Python 3.11, 3.12 and 3.13, pip resolves environment.txt
as it would on that machine, from binary wheels only and without installing anything::

    pip install --dry-run --ignore-installed --only-binary=:all: --target TMP \\
        --python-version 3.12 --implementation cp --platform TAG [--platform TAG …] \\
        -r environment.txt

The fifteen resolutions (metadata only: no wheel is downloaded whole) run five at a time, one
pip process each (about 14 s of CPU each; fifteen at once would crowd the rig soak beside
them). A pin with no wheel for a platform fails that platform's test, naming the package and
what pip said; an index that cannot be reached fails every test saying so.

The tags: pip widens a macOS tag to the older macOS versions (``macosx_14_0_arm64`` also takes
wheels built for 11 to 13) but not a Linux one, so Linux gets the manylinux tags a machine with
glibc 2.35 accepts (Ubuntu 22.04; Debian 12 has 2.36), down to manylinux2014 (glibc 2.17).
macOS on Apple silicon: 14 (Sonoma, the oldest macOS Apple still updates); on Intel: 12
(Monterey, the last macOS of many Intel Macs still in students' hands).
"""

from __future__ import annotations

import re
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

pytestmark = pytest.mark.long

ENVIRONMENT = Path(__file__).resolve().parents[2] / "environment.txt"
PYTHONS = ("3.11", "3.12", "3.13")


def _manylinux(arch: str, glibc_minor: int = 35) -> tuple[str, ...]:
    return (*(f"manylinux_2_{m}_{arch}" for m in range(glibc_minor, 16, -1)),
            f"manylinux2014_{arch}")


PLATFORMS = {
    "Windows x86-64": ("win_amd64",),
    "macOS arm64": ("macosx_14_0_arm64",),
    "macOS x86-64": ("macosx_12_0_x86_64",),
    "Linux aarch64": _manylinux("aarch64"),
    "Linux x86-64": _manylinux("x86_64"),
}
CASES = [(name, py) for name in PLATFORMS for py in PYTHONS]

# pip's words when it could not talk to the index at all
_UNREACHABLE = re.compile(r"NewConnectionError|Failed to establish a new connection|"
                          r"Temporary failure in name resolution|Name or service not known|"
                          r"ConnectTimeoutError|Max retries exceeded|ProxyError|SSLError|"
                          r"Network is unreachable|Connection refused")
_NO_WHEEL = re.compile(r"Could not find a version that satisfies the requirement (\S+)"
                       r"(?: \(from versions: ([^)]*)\))?")
TIMEOUT = 600   # s for one resolution: metadata of about 140 packages


def _resolve(platform: str, python: str) -> str | None:
    """None when environment.txt resolves for (platform, python), else why not."""
    tags = [a for tag in PLATFORMS[platform] for a in ("--platform", tag)]
    with tempfile.TemporaryDirectory(prefix="labkit-wheels-") as target:
        cmd = [sys.executable, "-m", "pip", "install", "--dry-run", "--ignore-installed",
               "--only-binary=:all:", "--target", target, "--python-version", python,
               "--implementation", "cp", *tags, "--timeout", "60", "--retries", "2",
               "--quiet", "--no-color", "-r", str(ENVIRONMENT)]
        try:
            done = subprocess.run(cmd, capture_output=True, text=True, timeout=TIMEOUT,
                                  stdin=subprocess.DEVNULL)
        except subprocess.TimeoutExpired:
            return f"pip did not finish in {TIMEOUT} s (is the package index reachable?)"
    if done.returncode == 0:
        return None
    said = (done.stderr + done.stdout).strip()
    if _UNREACHABLE.search(said):
        return f"the package index could not be reached: {said[-600:]}"
    missing = _NO_WHEEL.search(said)
    if missing:
        versions = missing.group(2)
        return (f"{missing.group(1)} has no wheel for it (wheels of other versions: "
                f"{versions or 'none'}); pip said: {said[-600:]}")
    return f"pip failed (status {done.returncode}): {said[-1200:]}"


@pytest.fixture(scope="module")
def resolutions():
    with ThreadPoolExecutor(max_workers=5) as pool:
        outcomes = pool.map(lambda case: _resolve(*case), CASES)
        return dict(zip(CASES, outcomes, strict=True))


def test_the_platforms_tags_are_what_pip_takes():
    from pip._internal.utils.compatibility_tags import get_supported

    mac = {t.platform for t in get_supported(platforms=["macosx_14_0_arm64"])}
    assert "macosx_11_0_arm64" in mac, "pip no longer widens a macOS tag to older versions"
    linux = {t.platform for t in get_supported(platforms=list(PLATFORMS["Linux aarch64"]))}
    assert {"manylinux_2_28_aarch64", "manylinux_2_17_aarch64",
            "manylinux2014_aarch64"} <= linux


@pytest.mark.parametrize(("platform", "python"), CASES, ids=[f"{p}-{v}" for p, v in CASES])
def test_environment_resolves_from_wheels(resolutions, platform, python):
    why = resolutions[(platform, python)]
    assert why is None, f"environment.txt on {platform}, Python {python}: {why}"
