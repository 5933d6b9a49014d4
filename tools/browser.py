"""Drive labkit's notebooks in a real JupyterLab and headless Chromium (Playwright).

Shared by ``tests/system/test_browser.py`` and ``benchmarks/bench_browser.py``. The
browser is Debian's ``chromium`` package (``.ci/run`` installs it); Playwright
comes from ``environment.txt`` and is only pointed at that binary, never asked
to download one. JupyterLab runs from the project's own environment, with every
Jupyter, IPython and matplotlib folder in a temporary directory, so a run
neither depends on nor changes a user's setup, and on copies of the notebooks,
so nothing is ever saved back into ``notebooks/``.

Typical use::

    with lab_session(tmp_dir) as lab, chromium_page(tmp_dir) as page:
        open_notebook(page, lab, lab.add_notebook(NOTEBOOKS / "01_first_principles.ipynb"))
        run_all_cells(page)
"""

from __future__ import annotations

import json
import os
import re
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.request
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # Playwright is imported only where a browser is started
    from playwright.sync_api import Locator, Page

ROOT = Path(__file__).resolve().parent.parent
NOTEBOOKS = ROOT / "notebooks"
JUPYTER = Path(sys.executable).parent / "jupyter"
CHROMIUM = Path(os.environ.get("LABKIT_CHROMIUM", "/usr/lib/chromium/chromium"))
# Quiet on a closed network (see shared/notes/browser-testing.md).
CHROMIUM_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                  "--no-first-run", "--disable-background-networking",
                  "--disable-component-update", "--disable-sync"]
# Generous: two loaded cores may take a while to start a kernel and import labkit.
SERVER_START_S = 120.0
KERNEL_IDLE_MS = 240_000
RUN_ALL_MS = 600_000
# How an uncaught exception's last line reads ("ValueError: ...").
EXCEPTION_LINE = re.compile(r"^\w+(Error|Exception)\b", re.MULTILINE)

# User settings written into the temporary settings folder: no news or update
# prompts, and every cell rendered (JupyterLab 4.6 otherwise skips off-screen
# cells, which a test would have to scroll to first).
LAB_SETTINGS = {
    "@jupyterlab/apputils-extension/notification.jupyterlab-settings":
        {"fetchNews": "false", "checkForUpdates": False},
    "@jupyterlab/notebook-extension/tracker.jupyterlab-settings":
        {"windowingMode": "none"},
}


def missing_browser_parts() -> str | None:
    """What is missing to run a notebook in the browser, as an install hint; None if nothing."""
    missing = []
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        missing.append("Playwright (`pip install -r environment.txt`, or `make`)")
    if not CHROMIUM.is_file():
        missing.append(f"Chromium at {CHROMIUM} (`apt-get install chromium`, as .ci/run does; "
                       "never `playwright install`)")
    if not JUPYTER.is_file():
        missing.append(f"JupyterLab at {JUPYTER} (`make`)")
    return "; ".join(missing) or None


@dataclass
class Lab:
    """A running JupyterLab server serving ``root`` (a temporary folder)."""

    url: str
    token: str
    root: Path
    process: subprocess.Popen

    def add_notebook(self, source: Path) -> str:
        """Copy a notebook into the served folder; return its name there."""
        shutil.copy(source, self.root / source.name)
        return source.name

    def api(self, path: str, method: str = "GET") -> object:
        """Call a REST API path (``/api/...``); decode its JSON answer (None if empty)."""
        request = urllib.request.Request(self.url + path, method=method,
                                         headers={"Authorization": f"token {self.token}"})
        with urllib.request.urlopen(request, timeout=30) as response:
            body = response.read()
        return json.loads(body) if body else None

    def shut_down_kernels(self) -> None:
        """Stop every kernel of this server (kernels run in their own process groups)."""
        for kernel in self.api("/api/kernels"):
            self.api(f"/api/kernels/{kernel['id']}", method="DELETE")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _isolated_env(home: Path) -> dict[str, str]:
    """The server's environment: every Jupyter/IPython/matplotlib folder under ``home``."""
    env = dict(os.environ)
    folders = {"JUPYTER_CONFIG_DIR": "config", "JUPYTER_DATA_DIR": "data",
               "JUPYTER_RUNTIME_DIR": "runtime", "JUPYTERLAB_SETTINGS_DIR": "settings",
               "JUPYTERLAB_WORKSPACES_DIR": "workspaces", "IPYTHONDIR": "ipython",
               "MPLCONFIGDIR": "matplotlib"}
    for var, name in folders.items():
        (home / name).mkdir(parents=True, exist_ok=True)
        env[var] = str(home / name)
    env.pop("JUPYTER_PATH", None)
    env["JUPYTER_PLATFORM_DIRS"] = "1"
    # What `make lab` gives a student's kernel.
    env["MPLBACKEND"] = "module://matplotlib_inline.backend_inline"
    env.setdefault("OMP_NUM_THREADS", "1")
    env.setdefault("OPENBLAS_NUM_THREADS", "1")
    return env


def _write_lab_settings(settings_dir: Path) -> None:
    for name, values in LAB_SETTINGS.items():
        path = settings_dir / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(values))


def _wait_until_serving(lab: Lab, log: Path) -> None:
    deadline = time.monotonic() + SERVER_START_S
    while time.monotonic() < deadline:
        if lab.process.poll() is not None:
            raise RuntimeError(f"JupyterLab exited ({lab.process.returncode}):\n"
                               + log.read_text()[-3000:])
        try:
            lab.api("/api/status")
            return
        except (urllib.error.URLError, ConnectionError, TimeoutError):
            time.sleep(0.5)
    raise TimeoutError(f"JupyterLab did not answer in {SERVER_START_S:.0f} s:\n"
                       + log.read_text()[-3000:])


def _stop(process: subprocess.Popen) -> None:
    """Stop the server (its own process group): ^C twice, then SIGTERM, then SIGKILL."""
    if process.poll() is not None:
        return
    for sig, wait in ((signal.SIGINT, 15), (signal.SIGTERM, 10), (signal.SIGKILL, 5)):
        try:
            os.killpg(process.pid, sig)
            if sig == signal.SIGINT:  # the server asks for a second ^C to confirm
                time.sleep(0.3)
                os.killpg(process.pid, sig)
            process.wait(timeout=wait)
            return
        except subprocess.TimeoutExpired:
            continue
        except ProcessLookupError:
            return


def disable_lab_extension(work_dir: Path, name: str) -> None:
    """Make the JupyterLab that :func:`lab_session` starts in ``work_dir`` load without the
    front-end extension ``name`` (``labconfig/page_config.json`` in its isolated config)."""
    labconfig = work_dir / "jupyter-home" / "config" / "labconfig"
    labconfig.mkdir(parents=True, exist_ok=True)
    (labconfig / "page_config.json").write_text(json.dumps({"disabledExtensions": {name: True}}))


@contextmanager
def lab_session(work_dir: Path) -> Iterator[Lab]:
    """Start JupyterLab from this environment on 127.0.0.1, stop it (and its kernels) after."""
    home, root = work_dir / "jupyter-home", work_dir / "served"
    root.mkdir(parents=True, exist_ok=True)
    env = _isolated_env(home)
    _write_lab_settings(Path(env["JUPYTERLAB_SETTINGS_DIR"]))
    token, port = secrets.token_hex(16), _free_port()
    command = [str(JUPYTER), "lab", "--no-browser", "--ip=127.0.0.1", f"--port={port}",
               f"--IdentityProvider.token={token}", f"--ServerApp.root_dir={root}",
               "--LabApp.check_for_updates_class=jupyterlab.NeverCheckForUpdate",
               "--LabApp.news_url=None", "--ServerApp.port_retries=0"]
    if os.geteuid() == 0:
        command.append("--allow-root")
    log = work_dir / "jupyterlab.log"
    with log.open("w") as out:
        process = subprocess.Popen(command, env=env, stdout=out, stderr=subprocess.STDOUT,
                                   cwd=root, start_new_session=True)
    lab = Lab(f"http://127.0.0.1:{port}", token, root, process)
    try:
        _wait_until_serving(lab, log)
        yield lab
    finally:
        try:
            lab.shut_down_kernels()
        except (OSError, urllib.error.URLError):
            pass  # the server is gone already; stopping it below is all that is left
        _stop(process)


@contextmanager
def voila_session(work_dir: Path) -> Iterator[str]:
    """Write the lecture demos' pages and serve them with Voilà on 127.0.0.1 (as ``make
    demo`` does, its folders isolated like JupyterLab's); yield the base URL, stop it after."""
    from labkit.course.demos import voila_command

    home, root = work_dir / "voila-home", work_dir / "demos"
    env = _isolated_env(home)
    # written as labkit demo writes them: signed in the same (isolated) home Voilà reads
    subprocess.run([sys.executable, "-c", "import sys; "
                    "from labkit.course.demos import write_pages; "
                    "write_pages(sys.argv[1])", str(root)], env=env, check=True, timeout=120)
    port = _free_port()
    log = work_dir / "voila.log"
    with log.open("w") as out:
        process = subprocess.Popen(voila_command(root, port=port), env=env, stdout=out,
                                   stderr=subprocess.STDOUT, cwd=root, start_new_session=True)
    url = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + SERVER_START_S
        while True:
            if process.poll() is not None:
                raise RuntimeError(f"Voilà exited ({process.returncode}):\n"
                                   + log.read_text()[-3000:])
            try:
                with urllib.request.urlopen(url + "/", timeout=5):
                    break
            except (urllib.error.URLError, ConnectionError, TimeoutError):
                if time.monotonic() > deadline:
                    raise TimeoutError(f"Voilà did not answer in {SERVER_START_S:.0f} s:\n"
                                       + log.read_text()[-3000:]) from None
                time.sleep(0.5)
        yield url
    finally:
        _stop(process)


@contextmanager
def chromium_page(work_dir: Path, *, timeout_ms: float = 60_000) -> Iterator[Page]:
    """A page of headless Debian Chromium with a fresh profile; closed after."""
    from playwright.sync_api import sync_playwright

    profile = work_dir / "chromium-profile"
    with sync_playwright() as p:
        context = p.chromium.launch_persistent_context(
            str(profile), executable_path=str(CHROMIUM), headless=True,
            args=CHROMIUM_FLAGS, viewport={"width": 1400, "height": 1000})
        try:
            page = context.pages[0] if context.pages else context.new_page()
            page.set_default_timeout(timeout_ms)
            # Leaving a notebook with unsaved outputs asks "leave the page?": yes.
            page.on("dialog", lambda dialog: dialog.accept())
            yield page
        finally:
            context.close()


def kernel_drawn_copy(notebook: str, folder: Path) -> Path:
    """A copy of lesson ``notebook`` in ``folder`` whose first cell selects the kernel-drawn
    dashboards (the fallback path: ``LABKIT_DASHBOARD=kernel``, read when a dashboard is
    displayed)."""
    import nbformat

    nb = nbformat.read(NOTEBOOKS / notebook, as_version=4)
    nb.cells.insert(0, nbformat.v4.new_code_cell(
        "import os\nos.environ['LABKIT_DASHBOARD'] = 'kernel'"))
    path = folder / notebook.replace(".ipynb", "_kernel_drawn.ipynb")
    nbformat.write(nb, path)
    return path


# The ES module a test gives the in-browser dashboards instead of labkit's: it throws on import.
BROKEN_MODULE = "throw new Error('labkit browser test: this module fails on import');"


def broken_widget_copy(notebook: str, folder: Path) -> Path:
    """A copy of lesson ``notebook`` in ``folder`` whose first cell gives the in-browser
    dashboards :data:`BROKEN_MODULE` for their ES module (read when the first is displayed),
    so the page cannot draw them and the kernel's fallback must (``with_fallback``). The
    test's own cell: labkit has no switch for it."""
    import nbformat

    nb = nbformat.read(NOTEBOOKS / notebook, as_version=4)
    nb.cells.insert(0, nbformat.v4.new_code_cell(
        "import labkit.widgets._inbrowser as _inbrowser\n"
        f"_inbrowser.MODULE = {BROKEN_MODULE!r}"))
    path = folder / notebook.replace(".ipynb", "_broken_widget.ipynb")
    nbformat.write(nb, path)
    return path


def open_notebook(page: Page, lab: Lab, name: str) -> None:
    """Open a served notebook in a fresh workspace and wait until its kernel is idle."""
    workspace = "w" + secrets.token_hex(4)
    page.goto(f"{lab.url}/lab/workspaces/{workspace}/tree/{name}?reset&token={lab.token}")
    page.locator(".jp-NotebookPanel .jp-Notebook").first.wait_for()
    _wait_for_kernel(lab, name)
    wait_for_idle_kernel(page)


def _wait_for_kernel(lab: Lab, name: str) -> None:
    """Wait until the server has a started, idle kernel for notebook ``name``.

    The page's idle indicator alone is not enough: it reads "idle" before the
    kernel exists, and Run All then asks which kernel to start.
    """
    deadline = time.monotonic() + KERNEL_IDLE_MS / 1e3
    while time.monotonic() < deadline:
        states = [s["kernel"]["execution_state"] for s in lab.api("/api/sessions")
                  if s.get("path") == name and s.get("kernel")]
        if "idle" in states:
            return
        time.sleep(0.5)
    raise TimeoutError(f"no idle kernel for {name} after {KERNEL_IDLE_MS / 1e3:.0f} s")


def wait_for_idle_kernel(page: Page) -> None:
    """Wait until the notebook's execution indicator says the kernel is idle."""
    page.locator(".jp-Notebook-ExecutionIndicator[data-status='idle']").wait_for(
        timeout=KERNEL_IDLE_MS)


def _accept_kernel_dialog(page: Page) -> None:
    """If JupyterLab asks which kernel to use, take the one it proposes (the notebook's)."""
    dialog = page.locator(".jp-Dialog").filter(has_text="Select Kernel")
    if dialog.count():
        dialog.get_by_role("button", name="Select").click()


def run_all_cells(page: Page) -> None:
    """Run → Run All Cells, as a user would, then wait until every code cell has run.

    In a fresh kernel "every cell has run" means the prompts read [1], [2], … [n]
    in order. Before that, queued cells read [*] and cells not yet run [ ] (a
    notebook from disk stores counts only on its checked cells), so the wait
    cannot end early.
    """
    page.locator(".lm-MenuBar-itemLabel", has_text="Run").first.click()
    page.locator(".lm-Menu-itemLabel").get_by_text("Run All Cells", exact=True).click()
    _accept_kernel_dialog(page)
    page.wait_for_function(
        """() => {
            const prompts = [...document.querySelectorAll(
                '.jp-NotebookPanel:not(.lm-mod-hidden) .jp-CodeCell .jp-InputPrompt')];
            return prompts.length > 0
                && prompts.every((p, i) => p.textContent.trim() === `[${i + 1}]:`);
        }""", timeout=RUN_ALL_MS, polling=500)
    wait_for_idle_kernel(page)


def error_outputs(page: Page) -> list[str]:
    """Text of every output that shows a Python exception (tracebacks, not warnings)."""
    texts = page.locator(
        ".jp-OutputArea-output[data-mime-type='application/vnd.jupyter.stderr']"
    ).all_inner_texts()
    return [t for t in texts if "Traceback" in t or EXCEPTION_LINE.search(t)]


def image_digest(image: Locator) -> str:
    """SHA-256 of the PNG an ``<img>`` shows (ipywidgets' Image uses a blob: URL)."""
    return image.evaluate(
        """async img => {
            const bytes = await (await fetch(img.src)).arrayBuffer();
            const hash = await crypto.subtle.digest('SHA-256', bytes);
            return [...new Uint8Array(hash)].map(b => b.toString(16).padStart(2, '0')).join('');
        }""")


def wait_for_new_src(image: Locator, old_src: str, timeout_ms: float = 60_000) -> str:
    """Wait until an ``<img>`` shows another ``src`` than ``old_src``; return the new one."""
    image.page.wait_for_function("([img, old]) => img.src && img.src !== old",
                                 arg=[image.element_handle(), old_src], timeout=timeout_ms)
    return image.get_attribute("src")
