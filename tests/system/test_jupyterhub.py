"""A class on JupyterHub: the shipped ``deploy/jupyterhub/jupyterhub_config.py`` runs a real hub
(``jupyterhub`` from PyPI, ``configurable-http-proxy`` from npm), five students log in, take
the notebooks with the nbgitpuller link and run notebook 01 at the same time; every kernel
must finish without an error, and each student's server stays inside the memory limit the
config sets. The peak memory and the CPU time of each student are printed (README of
deploy/jupyterhub, "Limits").

Only the authenticator ("dummy": any name) and the spawner ("simple": processes of this user)
are the test's; everything else is the file a class runs. The class's own login (one account
per student, approved by the instructor) runs on a second hub: a student cannot log in as
another. A long run: make test-all.
"""

from __future__ import annotations

import asyncio
import csv
import json
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
import urllib.request
from pathlib import Path

import psutil
import pytest

ROOT = Path(__file__).resolve().parents[2]
DEPLOY = ROOT / "deploy" / "jupyterhub"
sys.path.insert(0, str(ROOT / "tools"))
import hub_class  # noqa: E402

from labkit.cli import main  # noqa: E402

pytestmark = pytest.mark.long

STUDENTS = [f"student{i}" for i in range(1, 6)]
NOTEBOOK = "notebooks/01_first_principles.ipynb"
PROXY = DEPLOY / "node_modules" / ".bin" / "configurable-http-proxy"


def _proxy() -> Path:
    """configurable-http-proxy from deploy/jupyterhub/package-lock.json (npm ci if missing)."""
    if PROXY.exists():
        return PROXY
    npm = shutil.which("npm")
    if npm is None:
        pytest.skip("npm is not available: the hub's proxy (configurable-http-proxy) comes from "
                    "npm (Debian's npm package), installed by npm ci --prefix deploy/jupyterhub")
    done = subprocess.run([npm, "ci", "--prefix", str(DEPLOY), "--no-audit", "--no-fund"],
                          capture_output=True, text=True)
    if done.returncode != 0 or not PROXY.exists():
        last = (done.stderr or done.stdout).strip().splitlines()[-1:] or ["no output"]
        pytest.skip(f"npm could not install configurable-http-proxy: {last[0]}")
    return PROXY


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _bytes(limit: str) -> float:
    """'1G' / '512M' (JupyterHub's ByteSpecification) → bytes."""
    units = {"K": 2**10, "M": 2**20, "G": 2**30, "T": 2**40}
    return float(limit[:-1]) * units[limit[-1]]


class MemoryWatch(threading.Thread):
    """Every 0.1 s, the resident memory of each student's server with its kernels (the
    process tree whose JUPYTERHUB_USER is theirs); keeps the peak and the CPU time used."""

    def __init__(self, names: list[str]) -> None:
        super().__init__(daemon=True)
        self.names = set(names)
        self.peak = dict.fromkeys(names, 0)
        self.cpu: dict[str, dict[int, float]] = {n: {} for n in names}
        self.stop = threading.Event()

    def _servers(self) -> dict[str, psutil.Process]:
        found = {}
        for proc in psutil.process_iter(["cmdline"]):
            try:
                if any("jupyterhub-singleuser" in part for part in proc.info["cmdline"] or []):
                    user = proc.environ().get("JUPYTERHUB_USER")
                    if user in self.names:
                        found[user] = proc
            except (psutil.NoSuchProcess, psutil.AccessDenied):
                continue
        return found

    def run(self) -> None:
        while not self.stop.is_set():
            for name, server in self._servers().items():
                total = 0
                try:
                    tree = [server, *server.children(recursive=True)]
                except psutil.NoSuchProcess:
                    continue
                for proc in tree:
                    try:
                        total += proc.memory_info().rss
                        times = proc.cpu_times()
                        self.cpu[name][proc.pid] = times.user + times.system
                    except psutil.NoSuchProcess:
                        pass
                self.peak[name] = max(self.peak[name], total)
            self.stop.wait(0.1)


def _start_hub(state: Path, auth: str):
    """The shipped config, then this test's driver: a service allowed to manage the class;
    the authenticator ``auth``, every server a process of this user. Yields the hub."""
    proxy = _proxy()
    token = secrets.token_hex(32)
    port = _free_port()
    (state / "test_config.py").write_text(
        "c = get_config()\n"
        f"load_subconfig({str(DEPLOY / 'jupyterhub_config.py')!r})\n"
        f"c.JupyterHub.services = [{{'name': 'class-driver', 'api_token': {token!r}}}]\n"
        "c.JupyterHub.load_roles = [{'name': 'class-driver', 'services': ['class-driver'],\n"
        "    'scopes': ['admin:users', 'admin:servers', 'tokens', 'access:servers']}]\n"
        f"c.ConfigurableHTTPProxy.api_url = 'http://127.0.0.1:{_free_port()}'\n"
        f"c.JupyterHub.hub_bind_url = 'http://127.0.0.1:{_free_port()}'\n")
    env = {**os.environ, "LABKIT_HUB_AUTH": auth, "LABKIT_HUB_SPAWNER": "simple",
           "LABKIT_HUB_URL": f"http://127.0.0.1:{port}", "LABKIT_HUB_STATE": str(state)}
    log = open(state / "hub.log", "w")
    process = subprocess.Popen([str(Path(sys.executable).with_name("jupyterhub")), "-f",
                                str(state / "test_config.py")], cwd=state, env=env,
                               stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    url = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + 120
    while True:
        try:
            urllib.request.urlopen(f"{url}/hub/api", timeout=2)
            break
        except OSError:
            if process.poll() is not None or time.monotonic() > deadline:
                log.close()
                pytest.fail(f"JupyterHub did not start ({proxy}):\n"
                            + (state / "hub.log").read_text()[-3000:])
            time.sleep(0.3)
    yield {"url": url, "token": token, "state": state, "process": process}
    process.send_signal(signal.SIGTERM)
    try:
        process.wait(30)
    except subprocess.TimeoutExpired:
        pass
    try:  # the servers and kernels it started, and the proxy
        os.killpg(process.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    log.close()


@pytest.fixture(scope="module")
def hub(tmp_path_factory):
    yield from _start_hub(tmp_path_factory.mktemp("hub"), "dummy")


@pytest.fixture(scope="module")
def native_hub(tmp_path_factory):
    """The class's default login: an account per student, approved by the instructor
    (NativeAuthenticator, from deploy/jupyterhub/requirements.txt, installed as make hub does)."""
    requirements = DEPLOY / "requirements.txt"
    done = subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "-r",
                           str(requirements)], capture_output=True, text=True)
    if done.returncode != 0:
        pytest.fail(f"pip could not install {requirements}: {done.stderr[-800:]}")
    yield from _start_hub(tmp_path_factory.mktemp("native-hub"), "native")


def test_a_student_cannot_log_in_as_another(native_hub):
    """Before, one shared class password let any student log in under any name."""
    passwords = {"instructor": "torque-constant-K-1.28", "alice": "alice-rise-time-0.21",
                 "bob": "bob-settling-band-2pc", "carol": "carol-never-approved-9"}

    async def go():
        hub = hub_class.Hub(native_hub["url"], native_hub["token"], timeout=60)
        for name, password in passwords.items():
            await hub.sign_up(name, password)
        refused = []

        async def refused_login(name, password):
            try:
                await hub.log_in(name, password)
            except RuntimeError:
                refused.append((name, password))

        await refused_login("alice", passwords["alice"])          # not yet approved
        admin = await hub.log_in("instructor", passwords["instructor"])  # approved at once
        for student in ("alice", "bob"):
            await hub.authorize(student, admin)
        await hub.log_in("alice", passwords["alice"])              # now she can
        await hub.log_in("bob", passwords["bob"])
        await refused_login("bob", passwords["alice"])             # her password, his name
        await refused_login("alice", passwords["bob"])
        await refused_login("carol", passwords["carol"])           # never approved
        taken = await hub.sign_up("alice", "mallory-takes-over-1")  # her name again
        await refused_login("alice", "mallory-takes-over-1")
        return refused, taken

    refused, taken = asyncio.run(go())
    assert refused == [("alice", "alice-rise-time-0.21"), ("bob", "alice-rise-time-0.21"),
                       ("alice", "bob-settling-band-2pc"),
                       ("carol", "carol-never-approved-9"), ("alice", "mallory-takes-over-1")]
    assert "username is already in use" in taken


TOKENS: dict[str, str] = {}   # each student's own token, for the grading test


async def _student(hub: hub_class.Hub, name: str, link: str) -> hub_class.StudentRun:
    session = await hub.log_in(name, "any password")
    token = TOKENS[name] = await hub.user_token(name)
    await hub.start_server(name, token)
    await hub.pull(name, token, session, link)
    run = await hub.run_notebook(name, token, f"labkit/{NOTEBOOK}")
    run.pulled = True
    return run


def test_five_students_run_notebook_01_at_once(hub, request):
    client = hub_class.Hub(hub["url"], hub["token"])
    link = hub_class.nbgitpuller_link(hub["url"], f"file://{_course_repository(hub['state'])}",
                                      NOTEBOOK, branch="main")
    watch = MemoryWatch(STUDENTS)
    watch.start()
    start = time.monotonic()

    async def everyone():
        return await asyncio.gather(*(_student(client, n, link) for n in STUDENTS))

    try:
        runs = asyncio.run(everyone())
    finally:
        watch.stop.set()
        watch.join()
    elapsed = time.monotonic() - start
    limit = _bytes(_config_value("MEMORY_LIMIT"))
    lines = [f"{r.name}: {r.cells} cells in {r.seconds:.1f} s, peak "
             f"{watch.peak[r.name] / 2**20:.0f} MiB, CPU {sum(watch.cpu[r.name].values()):.1f} s"
             for r in runs]
    _report(request, f"JupyterHub: {len(runs)} students ran notebook 01 at once in "
                     f"{elapsed:.1f} s", lines)
    for run in runs:
        assert run.pulled and run.cells > 5, run
        assert run.errors == [], f"{run.name}: {run.errors}"
        home = hub["state"] / "home" / run.name / "labkit"
        assert (home / NOTEBOOK).is_file(), f"nbgitpuller left no {NOTEBOOK} in {home}"
        assert 0 < watch.peak[run.name] < limit, \
            f"{run.name} peaked at {watch.peak[run.name] / 2**20:.0f} MiB: over the limit"


def _course_repository(state: Path) -> Path:
    """The course's copy of labkit that the link pulls: this commit, as branch main of a bare
    clone (what a course keeps on GitHub; a CI checkout may be on no branch at all)."""
    course = state / "labkit.git"
    git = ["git", "-c", "advice.detachedHead=false"]
    subprocess.run([*git, "clone", "--quiet", "--bare", str(ROOT), str(course)], check=True)
    head = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True,
                          text=True, check=True).stdout.strip()
    subprocess.run(["git", "-C", str(course), "branch", "-f", "main", head], check=True)
    return course


def _config_value(name: str) -> str:
    for line in (DEPLOY / "jupyterhub_config.py").read_text().splitlines():
        if line.startswith(f"{name} = "):
            return line.split("=", 1)[1].strip().strip('"')
    raise AssertionError(f"no {name} in deploy/jupyterhub/jupyterhub_config.py")


def _report(request, title: str, lines: list[str]) -> None:
    plugins = request.config.pluginmanager
    reporter, capture = plugins.get_plugin("terminalreporter"), plugins.get_plugin("capturemanager")
    if reporter is not None and capture is not None:
        with capture.global_and_fixture_disabled():
            reporter.write_line(f"\n{title}")
            for line in lines:
                reporter.write_line(f"  {line}")


def test_the_class_is_collected_from_the_hub_and_graded(hub, tmp_path, capsys):
    """After the lab: one student saves the answers (through the server, as JupyterLab does),
    the others hand in the exercise as pulled, one swaps it for a link to the solutions;
    labkit collect takes what is theirs, labkit grade grades it (deploy/jupyterhub/README.md,
    "Collecting and grading")."""
    if set(TOKENS) != set(STUDENTS):
        pytest.skip("needs the class logged in by test_five_students_run_notebook_01_at_once")
    client = hub_class.Hub(hub["url"], hub["token"])
    exercise = "labkit/exercises/01_modelling.ipynb"
    answers = json.loads((ROOT / "solutions" / "01_modelling.ipynb").read_text())
    asyncio.run(client.save("student1", TOKENS["student1"], exercise, answers))
    linked = hub["state"] / "home" / "student3" / exercise
    linked.unlink()
    linked.symlink_to(ROOT / "solutions" / "01_modelling.ipynb")
    pattern = f"{hub['state']}/home/{{student}}/{exercise}"
    assert main(["collect", pattern, "--out", str(tmp_path / "submissions")]) == 0
    out, err = capsys.readouterr()
    assert "collected 4 notebook(s) of 4 student(s)" in out, out
    assert "student3" in err and "symbolic link" in err, err
    book = tmp_path / "gradebook.csv"
    files = sorted(str(p) for p in (tmp_path / "submissions").glob("*/*.ipynb"))
    assert main(["grade", *files, "--solutions", str(ROOT / "solutions"), "--out", str(book),
                 "--jobs", "2"]) == 0
    with open(book, newline="") as f:
        rows = {row["student"]: row for row in csv.DictReader(f)}
    assert sorted(rows) == ["student1", "student2", "student4", "student5"]
    assert float(rows["student1"]["total"]) == float(rows["student1"]["max"]) > 0, rows
    for name in ("student2", "student4", "student5"):
        assert float(rows[name]["total"]) == 0.0, rows[name]
