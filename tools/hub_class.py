"""A class on a JupyterHub, driven through its REST API: students log in, take the notebooks
with the nbgitpuller link, and run a notebook in their own kernels, all at once.

Used by ``tests/system/test_jupyterhub.py`` against a hub it starts from
``deploy/jupyterhub/jupyterhub_config.py``; it speaks only HTTP and the kernel websocket, so it
can also try a real class's hub before the first lecture (a service token with the
``admin:users``, ``admin:servers``, ``tokens`` and ``access:servers`` scopes).

Written here because no package drives a hub's single-user servers and kernels end to end: the
hub's REST API starts the servers, Jupyter Server's REST API starts the kernels, and each cell
goes over the kernel's websocket (Jupyter's JSON message protocol, as JupyterLab sends it).
"""

from __future__ import annotations

import asyncio
import json
import struct
import time
import uuid
from dataclasses import dataclass, field
from urllib.parse import quote, urlencode

from tornado.httpclient import AsyncHTTPClient, HTTPRequest
from tornado.websocket import websocket_connect

__all__ = ["StudentRun", "Hub", "nbgitpuller_link"]


def nbgitpuller_link(hub: str, repo: str, notebook: str, *, branch: str = "main",
                     folder: str = "labkit") -> str:
    """The link that gives a student the repository (cloned on first use, merged after) and
    opens ``notebook`` in JupyterLab.

    Parameters
    ----------
    hub : str
        The hub's address, e.g. ``https://hub.example.edu``.
    repo : str
        What ``git clone`` takes: the course's copy of labkit.
    notebook : str
        Path inside the repository, e.g. ``notebooks/01_first_principles.ipynb``.
    branch : str
        Branch to pull.
    folder : str
        Folder it lands in, in the student's home (``labkit``).
    """
    query = urlencode({"repo": repo, "branch": branch, "targetpath": folder,
                       "urlpath": f"lab/tree/{folder}/{notebook}"}, quote_via=quote)
    return f"{hub.rstrip('/')}/hub/user-redirect/git-pull?{query}"


@dataclass
class StudentRun:
    """What happened to one student: the cells run, the errors met, the time it took."""

    name: str
    cells: int = 0
    errors: list[str] = field(default_factory=list)
    pulled: bool = False
    seconds: float = 0.0


class Hub:
    """A hub at ``url`` (``http://host:port``) and a service token that may manage users."""

    def __init__(self, url: str, token: str, *, timeout: float = 300.0) -> None:
        self.url, self.token, self.timeout = url.rstrip("/"), token, timeout

    @property
    def http(self) -> AsyncHTTPClient:
        """Tornado's client of the running event loop (one per loop: each asyncio.run)."""
        return AsyncHTTPClient()

    async def _call(self, method: str, path: str, *, token: str | None = None, body=None,
                    headers: dict | None = None, follow: bool = True, raw: bool = False):
        request = HTTPRequest(
            self.url + path, method=method, follow_redirects=follow,
            headers={"Authorization": f"token {token or self.token}", **(headers or {})},
            body=None if body is None else (body if isinstance(body, str) else json.dumps(body)),
            allow_nonstandard_methods=True, request_timeout=self.timeout)
        response = await self.http.fetch(request, raise_error=False)
        if response.code >= 400 or (follow and response.code >= 300):
            text = response.body.decode(errors="replace")[:400] if response.body else ""
            raise RuntimeError(f"{method} {path}: HTTP {response.code} {text}")
        if raw:
            return response
        return json.loads(response.body) if response.body else None

    async def log_in(self, name: str, password: str) -> dict[str, str]:
        """Log in through the login form, as a browser does (the authenticator decides);
        returns the session's cookies (the hub's pages, unlike its API, take no token)."""
        page = await self.http.fetch(self.url + "/hub/login", raise_error=False)
        cookies = _cookies(page)
        xsrf = cookies.get("_xsrf", "")
        form = urlencode({"username": name, "password": password, "_xsrf": xsrf})
        request = HTTPRequest(self.url + "/hub/login?next=", method="POST", body=form,
                              follow_redirects=False, request_timeout=self.timeout,
                              headers={"Cookie": "; ".join(f"{k}={v}" for k, v in cookies.items())})
        response = await self.http.fetch(request, raise_error=False)
        session = _cookies(response)
        if response.code != 302 or "jupyterhub-hub-login" not in session:
            raise RuntimeError(f"{name} could not log in: HTTP {response.code}")
        return session

    async def _form(self, page: str, fields: dict[str, str],
                    cookies: dict[str, str] | None = None):
        """POST ``fields`` to the form at ``page`` as a browser does (its _xsrf cookie first)."""
        got = await self.http.fetch(self.url + page, raise_error=False)
        jar = {**(cookies or {}), **_cookies(got)}
        form = urlencode({**fields, "_xsrf": jar.get("_xsrf", "")})
        request = HTTPRequest(self.url + page, method="POST", body=form, follow_redirects=False,
                              request_timeout=self.timeout,
                              headers={"Cookie": "; ".join(f"{k}={v}" for k, v in jar.items())})
        return await self.http.fetch(request, raise_error=False)

    async def sign_up(self, name: str, password: str) -> str:
        """Sign up at /hub/signup (NativeAuthenticator); returns the page's text."""
        response = await self._form("/hub/signup", {
            "username": name, "signup_password": password,
            "signup_password_confirmation": password})
        if response.code != 200:
            raise RuntimeError(f"{name} could not sign up: HTTP {response.code}")
        return response.body.decode(errors="replace")

    async def authorize(self, name: str, admin_session: dict[str, str]) -> None:
        """Approve ``name``'s sign-up as the admin whose login gave ``admin_session``."""
        request = HTTPRequest(self.url + f"/hub/authorize/{name}", follow_redirects=False,
                              request_timeout=self.timeout, headers={"Cookie": "; ".join(
                                  f"{k}={v}" for k, v in admin_session.items())})
        response = await self.http.fetch(request, raise_error=False)
        if response.code != 302:
            raise RuntimeError(f"the admin could not approve {name}: HTTP {response.code}")

    async def user_token(self, name: str) -> str:
        """A token of the student's own (only their server answers it)."""
        got = await self._call("POST", f"/hub/api/users/{name}/tokens",
                               body={"note": "labkit class test", "expires_in": 3600})
        return got["token"]

    async def start_server(self, name: str, token: str) -> None:
        """Ask for the student's server and wait until the hub says it is ready."""
        await self._call("POST", f"/hub/api/users/{name}/server", token=token, body={})
        deadline = time.monotonic() + self.timeout
        while time.monotonic() < deadline:
            user = await self._call("GET", f"/hub/api/users/{name}", token=token)
            server = user.get("servers", {}).get("")
            if server and server.get("ready"):
                return
            await asyncio.sleep(0.5)
        raise RuntimeError(f"{name}'s server was not ready after {self.timeout:.0f} s")

    async def stop_server(self, name: str) -> None:
        await self._call("DELETE", f"/hub/api/users/{name}/server", body=None)

    async def pull(self, name: str, token: str, session: dict[str, str], link: str) -> None:
        """Follow the nbgitpuller link as the student's browser would (with the login's
        ``session`` cookies), then run the pull it leads to (nbgitpuller's event stream)."""
        path = link[len(self.url):] if link.startswith(self.url) else link
        cookie = "; ".join(f"{k}={v}" for k, v in session.items())
        target, hops = path, []
        while not target.split("?", 1)[0].endswith(f"/user/{name}/git-pull"):
            if len(hops) == 5:
                raise RuntimeError(f"the nbgitpuller link led {name} round {hops}")
            redirect = await self._call("GET", target, token=token, follow=False, raw=True,
                                        headers={"Cookie": cookie})
            if redirect.code not in (301, 302, 303, 307):
                raise RuntimeError(f"the nbgitpuller link led {name} to {target!r} "
                                   f"(HTTP {redirect.code}) after {hops}")
            target = redirect.headers["Location"]
            hops.append(target.split("?", 1)[0])
        query = target.split("?", 1)[1]
        page = await self._call("GET", f"/user/{name}/git-pull?{query}", token=token, raw=True)
        if b"nbgitpuller" not in page.body.lower():
            raise RuntimeError(f"{name}'s git-pull page is not nbgitpuller's")
        stream = await self._call("GET", f"/user/{name}/git-pull/api?{query}", token=token,
                                  raw=True)
        events = [json.loads(line[5:]) for line in stream.body.decode().splitlines()
                  if line.startswith("data:")]
        if not events or events[-1].get("phase") != "finished":
            raise RuntimeError(f"nbgitpuller did not finish for {name}: {events[-3:]}")

    async def save(self, name: str, token: str, path: str, notebook: dict) -> None:
        """Save ``notebook`` at ``path`` in the student's home, as JupyterLab's save does."""
        await self._call("PUT", f"/user/{name}/api/contents/{path}", token=token,
                         body={"type": "notebook", "format": "json", "content": notebook})

    async def run_notebook(self, name: str, token: str, path: str) -> StudentRun:
        """Run every code cell of ``path`` (relative to the student's home) in a new kernel
        started in the notebook's folder; errors are collected, not raised."""
        run = StudentRun(name)
        start = time.monotonic()
        nb = (await self._call("GET", f"/user/{name}/api/contents/{path}?content=1",
                               token=token))["content"]
        folder = path.rsplit("/", 1)[0] if "/" in path else ""
        kernel = await self._call("POST", f"/user/{name}/api/kernels", token=token,
                                  body={"name": "python3", "path": folder})
        ws_url = self.url.replace("http", "ws", 1) + \
            f"/user/{name}/api/kernels/{kernel['id']}/channels"
        socket = await websocket_connect(HTTPRequest(
            ws_url, headers={"Authorization": f"token {token}"},
            request_timeout=self.timeout))
        session = uuid.uuid4().hex
        try:
            await _wait_until_ready(socket, session, self.timeout)
            for cell in nb["cells"]:
                if cell["cell_type"] != "code" or not "".join(cell["source"]).strip():
                    continue
                error = await _execute(socket, session, "".join(cell["source"]),
                                       self.timeout)
                run.cells += 1
                if error:
                    run.errors.append(f"cell {run.cells}: {error}")
        finally:
            socket.close()
            await self._call("DELETE", f"/user/{name}/api/kernels/{kernel['id']}",
                             token=token, body=None)
        run.seconds = time.monotonic() - start
        return run


def _message(session: str, kind: str, content: dict) -> tuple[str, str]:
    """A shell message of Jupyter's JSON websocket protocol: (its id, its text)."""
    msg_id = uuid.uuid4().hex
    return msg_id, json.dumps({
        "header": {"msg_id": msg_id, "msg_type": kind, "session": session, "username": "",
                   "version": "5.3", "date": ""},
        "parent_header": {}, "metadata": {}, "channel": "shell", "buffers": [],
        "content": content})


async def _wait_until_ready(socket, session: str, timeout: float) -> None:
    """Ask for kernel_info until the kernel answers (as JupyterLab and nbclient do): a request
    sent before the kernel's channels are up is lost, and its reply never comes."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        msg_id, text = _message(session, "kernel_info_request", {})
        await socket.write_message(text)
        answer_by = time.monotonic() + 2.0
        while (left := answer_by - time.monotonic()) > 0:
            try:
                message = await asyncio.wait_for(socket.read_message(), left)
            except TimeoutError:
                break
            if message is None:
                raise RuntimeError("the kernel's websocket closed before the kernel was ready")
            msg = _decode(message)
            if msg.get("parent_header", {}).get("msg_id") == msg_id and \
                    msg["header"]["msg_type"] == "kernel_info_reply":
                return
    raise RuntimeError(f"the kernel did not answer kernel_info within {timeout:.0f} s")


async def _execute(socket, session: str, code: str, timeout: float) -> str | None:
    """Send one execute_request; the error it raised ("Name: value"), or None."""
    msg_id, text = _message(session, "execute_request", {
        "code": code, "silent": False, "store_history": True, "user_expressions": {},
        "allow_stdin": False, "stop_on_error": True})
    await socket.write_message(text)
    error = None
    deadline = time.monotonic() + timeout
    while True:
        left = deadline - time.monotonic()
        if left <= 0:
            return f"no reply within {timeout:.0f} s"
        message = await asyncio.wait_for(socket.read_message(), left)
        if message is None:
            return "the kernel's websocket closed"
        msg = _decode(message)
        if msg.get("parent_header", {}).get("msg_id") != msg_id:
            continue
        kind = msg["header"]["msg_type"]
        if kind == "error":
            error = f"{msg['content']['ename']}: {msg['content']['evalue']}"
        elif kind == "execute_reply":
            if msg["content"]["status"] != "ok" and error is None:
                error = msg["content"].get("ename", msg["content"]["status"])
            return error


def _decode(message: str | bytes) -> dict:
    """A websocket message: JSON text, or (with binary buffers, e.g. a widget's image) the
    binary frame of Jupyter Server's protocol: count n, n offsets, the JSON, the buffers."""
    if isinstance(message, str):
        return json.loads(message)
    count = struct.unpack("!I", message[:4])[0]
    offsets = struct.unpack(f"!{count}I", message[4:4 * (count + 1)])
    end = offsets[1] if count > 1 else len(message)
    return json.loads(message[offsets[0]:end].decode())


def _cookies(response) -> dict[str, str]:
    """The cookies a response sets (name → value)."""
    out = {}
    for header in response.headers.get_list("Set-Cookie"):
        name, _, rest = header.partition("=")
        out[name.strip()] = rest.split(";", 1)[0]
    return out
