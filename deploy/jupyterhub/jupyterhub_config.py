# JupyterHub for a labkit class on one server (The Littlest JupyterHub's layout: one machine,
# a systemd unit per student, limits by systemd). Run from a clone of labkit in /opt/labkit:
#
#     sudo /opt/labkit/.venv/bin/jupyterhub -f /opt/labkit/deploy/jupyterhub/jupyterhub_config.py
#
# deploy/jupyterhub/README.md says how to install it and what each setting is for. Settings
# that differ between a class and a trial run come from the environment:
#
#   LABKIT_HUB_AUTH      "shared-password" (default: every student logs in with the class
#                        password and a name of their choice; LABKIT_HUB_PASSWORD, and
#                        LABKIT_HUB_ADMIN_PASSWORD for the instructor), "pam" (the server's
#                        own accounts) or "dummy" (any name and password: trials and tests)
#   LABKIT_HUB_SPAWNER   "systemd" (default: one transient unit per student, memory and CPU
#                        enforced; pip install jupyterhub-systemdspawner) or "simple" (every
#                        server a process of the hub's user, home /tmp/<name>: trials, tests)
#   LABKIT_HUB_URL       where the hub listens (default http://:8000)
#   LABKIT_HUB_STATE     folder for the hub's database and secrets (default: the current one)
#
# tests/test_jupyterhub.py starts this file with "dummy" and "simple", logs five students in,
# pulls the notebooks with the nbgitpuller link and runs notebook 01 for all five at once.

import os
import sys
from pathlib import Path

c = get_config()  # noqa: F821 — defined by JupyterHub when it loads this file

HERE = Path(__file__).resolve().parent
LABKIT = HERE.parents[1]
STATE = Path(os.environ.get("LABKIT_HUB_STATE", "."))

# --- what each student needs (measured: deploy/jupyterhub/README.md, "Limits") ---------------
# A student's server running notebook 01 peaks at 370 MiB (tests/test_jupyterhub.py); a kernel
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
auth = os.environ.get("LABKIT_HUB_AUTH", "shared-password")
c.Authenticator.admin_users = {"instructor"}
if auth == "shared-password":
    c.JupyterHub.authenticator_class = "shared-password"
    c.SharedPasswordAuthenticator.user_password = os.environ["LABKIT_HUB_PASSWORD"]
    c.SharedPasswordAuthenticator.admin_password = os.environ["LABKIT_HUB_ADMIN_PASSWORD"]
    c.Authenticator.allow_all = True
elif auth == "pam":
    c.JupyterHub.authenticator_class = "pam"
    c.Authenticator.allow_all = True
elif auth == "dummy":
    c.JupyterHub.authenticator_class = "dummy"
else:
    raise ValueError(f"LABKIT_HUB_AUTH={auth!r}: use 'shared-password', 'pam' or 'dummy'")

# --- the hub itself --------------------------------------------------------------------------
c.JupyterHub.bind_url = os.environ.get("LABKIT_HUB_URL", "http://:8000")
c.JupyterHub.db_url = f"sqlite:///{STATE / 'jupyterhub.sqlite'}"
c.JupyterHub.cookie_secret_file = str(STATE / "jupyterhub_cookie_secret")
c.JupyterHub.concurrent_spawn_limit = 20   # a lecture room logging in in the same minute
# the proxy, pinned in package.json (npm ci --prefix deploy/jupyterhub)
proxy = HERE / "node_modules" / ".bin" / "configurable-http-proxy"
if proxy.exists():
    c.ConfigurableHTTPProxy.command = [str(proxy)]
