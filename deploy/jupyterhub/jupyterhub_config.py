# JupyterHub for a labkit class on one server (The Littlest JupyterHub's layout: one machine,
# a systemd unit per student, limits by systemd). Run from a clone of labkit in /opt/labkit:
#
#     sudo /opt/labkit/.venv/bin/jupyterhub -f /opt/labkit/deploy/jupyterhub/jupyterhub_config.py
#
# deploy/jupyterhub/README.md says how to install it and what each setting is for. Settings
# that differ between a class and a trial run come from the environment:
#
#   LABKIT_HUB_AUTH      "native" (default: one account per student — each signs up at
#                        /hub/signup with a password of their own, and logs in only once the
#                        instructor has approved the sign-up at /hub/authorize; the instructor
#                        signs up first, as "instructor", and is approved at once), "pam" (the
#                        server's own accounts), "shared-password" (only by name: one class
#                        password, so anyone who knows it can log in under any name;
#                        LABKIT_HUB_PASSWORD and LABKIT_HUB_ADMIN_PASSWORD, refused when empty,
#                        shorter than 12 characters or a placeholder) or "dummy" (any name and
#                        password: trials and tests). A university login (OAuth, LTI):
#                        oauthenticator or ltiauthenticator, deploy/jupyterhub/README.md.
#   LABKIT_HUB_SPAWNER   "systemd" (default: one transient unit per student, memory and CPU
#                        enforced; pip install jupyterhub-systemdspawner) or "simple" (every
#                        server a process of the hub's user, home /tmp/<name>: trials, tests)
#   LABKIT_HUB_URL       where the hub listens (default http://:8000)
#   LABKIT_HUB_STATE     folder for the hub's database and secrets (default: the current one)
#
# tests/system/test_jupyterhub.py starts this file with "dummy" and "simple", logs five students in,
# pulls the notebooks with the nbgitpuller link and runs notebook 01 for all five at once.

import os
import sys
from pathlib import Path

c = get_config()  # noqa: F821 — defined by JupyterHub when it loads this file

HERE = Path(__file__).resolve().parent
LABKIT = HERE.parents[1]
STATE = Path(os.environ.get("LABKIT_HUB_STATE", "."))

# --- what each student needs (measured: deploy/jupyterhub/README.md, "Limits") ---------------
# A student's server running notebook 01 peaks at 370 MiB (tests/system/test_jupyterhub.py); a
# kernel
# alone at 190-270 MiB, 500 MiB for notebook 09 with its rig (benchmarks/bench_kernel_memory.py).
# 1 GiB holds the server with notebook 09 and another open. One core each: a GA or harmony
# search finishes while the student watches.
MEMORY_LIMIT = "1G"
MEMORY_GUARANTEE = "512M"
CPU_LIMIT = 1.0
CPU_GUARANTEE = 0.25

c.Spawner.mem_limit = MEMORY_LIMIT
c.Spawner.cpu_limit = CPU_LIMIT
c.Spawner.mem_guarantee = MEMORY_GUARANTEE
c.Spawner.cpu_guarantee = CPU_GUARANTEE
c.Spawner.default_url = "/lab"
c.Spawner.environment = {
    # one thread per kernel: a class of kernels on one server must not each start a BLAS
    # thread per core (the matrices are small; see benchmarks/)
    "OMP_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
    # the notebooks run on the shipped recordings unless a student chooses a rig
    "LABKIT_SOURCE": "recorded",
}
# the single-user server and kernels come from labkit's own environment (make lab built it)
c.Spawner.cmd = [str(Path(sys.executable).with_name("jupyterhub-singleuser"))]
c.Spawner.start_timeout = 120          # a class logging in at once on a busy server
c.Spawner.http_timeout = 120

spawner = os.environ.get("LABKIT_HUB_SPAWNER", "systemd")
if spawner == "simple" and os.geteuid() == 0:
    c.Spawner.args = ["--allow-root"]  # "simple" runs every server as the hub's user
if spawner == "systemd":
    c.JupyterHub.spawner_class = "systemdspawner.SystemdSpawner"
    c.SystemdSpawner.dynamic_users = True             # a system user per student, made by systemd
    c.SystemdSpawner.unit_name_template = "jupyter-{USERNAME}"
    c.SystemdSpawner.default_shell = "/bin/bash"
    c.SystemdSpawner.isolate_tmp = True
    c.SystemdSpawner.isolate_devices = True
    c.SystemdSpawner.disable_user_sudo = True
elif spawner == "simple":
    c.JupyterHub.spawner_class = "simple"              # SimpleLocalProcessSpawner
    c.SimpleLocalProcessSpawner.home_dir_template = str(STATE / "home" / "{username}")
else:
    raise ValueError(f"LABKIT_HUB_SPAWNER={spawner!r}: use 'systemd' or 'simple'")

# --- who logs in -----------------------------------------------------------------------------
PLACEHOLDERS = ("change me", "changeme", "change-me", "password", "secret", "xxx")


def class_password(variable: str) -> str:
    """A shared password from the environment, refused when empty, short or a placeholder."""
    value = os.environ.get(variable, "")
    if not value.strip():
        raise SystemExit(f"jupyterhub_config: {variable} is empty: set a password of your own "
                         f"(12 characters or more), or use LABKIT_HUB_AUTH=native")
    if len(value) < 12:
        raise SystemExit(f"jupyterhub_config: {variable} has {len(value)} characters: use 12 "
                         f"or more")
    if any(word in value.lower() for word in PLACEHOLDERS):
        raise SystemExit(f"jupyterhub_config: {variable} is a placeholder (it contains "
                         f"one of {', '.join(PLACEHOLDERS)}): set a password of your own")
    return value


auth = os.environ.get("LABKIT_HUB_AUTH", "native")
c.Authenticator.admin_users = {"instructor"}
if auth == "native":
    try:
        import nativeauthenticator
        from nativeauthenticator.handlers import LoginHandler as NativeLogin
    except ImportError:
        raise SystemExit("jupyterhub_config: LABKIT_HUB_AUTH=native needs NativeAuthenticator: "
                         f"{Path(sys.executable).with_name('pip')} install -r "
                         f"{HERE / 'requirements.txt'}") from None

    # NativeAuthenticator 1.3.0, its latest release, predates JupyterHub 6: its login handler
    # times itself with the handlers' statsd, which JupyterHub 6 dropped (every login was
    # HTTP 500), and JupyterHub 6 renders an error page through _render(sync=…). Bridged here
    # only while that is so (tests/system/test_jupyterhub.py logs students in through it).
    class _NoTimer:
        def timer(self, name):
            return self

        def start(self):
            return self

        def stop(self, send=True):
            pass

    if not hasattr(NativeLogin, "statsd"):
        NativeLogin.statsd = _NoTimer()
    if "sync" not in NativeLogin._render.__code__.co_varnames:
        _native_render = NativeLogin._render
        NativeLogin._render = lambda self, login_error=None, username=None, **_: \
            _native_render(self, login_error=login_error, username=username)

    c.JupyterHub.authenticator_class = "native"
    c.JupyterHub.template_paths = [str(Path(nativeauthenticator.__file__).parent / "templates")]
    c.NativeAuthenticator.open_signup = False          # the instructor approves each account
    c.NativeAuthenticator.minimum_password_length = 10
    c.NativeAuthenticator.check_common_password = True
    c.NativeAuthenticator.allowed_failed_logins = 5     # then a minute's wait: no guessing
    c.NativeAuthenticator.seconds_before_next_try = 60
    c.Authenticator.allow_all = True                    # every approved account (JupyterHub 5+)
elif auth == "shared-password":
    print("jupyterhub_config: LABKIT_HUB_AUTH=shared-password — one class password: anyone "
          "who knows it can log in under any student's name", file=sys.stderr)
    c.JupyterHub.authenticator_class = "shared-password"
    c.SharedPasswordAuthenticator.user_password = class_password("LABKIT_HUB_PASSWORD")
    c.SharedPasswordAuthenticator.admin_password = class_password("LABKIT_HUB_ADMIN_PASSWORD")
    c.Authenticator.allow_all = True
elif auth == "pam":
    c.JupyterHub.authenticator_class = "pam"
    c.Authenticator.allow_all = True
elif auth == "dummy":
    c.JupyterHub.authenticator_class = "dummy"
else:
    raise ValueError(f"LABKIT_HUB_AUTH={auth!r}: use 'native', 'pam', 'shared-password' or "
                     "'dummy'")

# --- the hub itself --------------------------------------------------------------------------
c.JupyterHub.bind_url = os.environ.get("LABKIT_HUB_URL", "http://:8000")
c.JupyterHub.db_url = f"sqlite:///{STATE / 'jupyterhub.sqlite'}"
c.JupyterHub.cookie_secret_file = str(STATE / "jupyterhub_cookie_secret")
c.JupyterHub.concurrent_spawn_limit = 20   # a lecture room logging in in the same minute
# the proxy, pinned in package.json (npm ci --prefix deploy/jupyterhub)
proxy = HERE / "node_modules" / ".bin" / "configurable-http-proxy"
if proxy.exists():
    c.ConfigurableHTTPProxy.command = [str(proxy)]
