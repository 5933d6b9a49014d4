"""The class hub's login (deploy/jupyterhub): one account per student by default, a shared
password only when chosen by name and never an empty, short or placeholder one.

The config file is run as JupyterHub runs it (``get_config()`` gives it a traitlets Config);
that a student cannot log in as another on a real hub is tests/system/test_jupyterhub.py's (long).
"""

from __future__ import annotations

import sys
import types
from pathlib import Path

import pytest
import yaml
from traitlets.config import Config

DEPLOY = Path(__file__).resolve().parents[2] / "deploy" / "jupyterhub"
CONFIG = DEPLOY / "jupyterhub_config.py"


class _LoginHandler:
    """NativeAuthenticator 1.3.0's login handler, as far as the config touches it."""

    def _render(self, login_error=None, username=None):
        return (login_error, username)


@pytest.fixture(autouse=True)
def native_authenticator(monkeypatch, tmp_path):
    """A stand-in for NativeAuthenticator (deploy/jupyterhub/requirements.txt, not in
    environment.txt): the config's choices are tested whether or not it is installed."""
    package = types.ModuleType("nativeauthenticator")
    package.__file__ = str(tmp_path / "nativeauthenticator" / "__init__.py")
    (tmp_path / "nativeauthenticator" / "templates").mkdir(parents=True)
    (tmp_path / "nativeauthenticator" / "templates" / "signup.html").write_text("")
    handlers = types.ModuleType("nativeauthenticator.handlers")
    handlers.LoginHandler = type("LoginHandler", (_LoginHandler,), {})
    package.handlers = handlers
    monkeypatch.setitem(sys.modules, "nativeauthenticator", package)
    monkeypatch.setitem(sys.modules, "nativeauthenticator.handlers", handlers)
    return handlers.LoginHandler


def _load(monkeypatch, **env) -> Config:
    for key in ("LABKIT_HUB_AUTH", "LABKIT_HUB_PASSWORD", "LABKIT_HUB_ADMIN_PASSWORD"):
        monkeypatch.delenv(key, raising=False)
    for key, value in env.items():
        monkeypatch.setenv(key, value)
    c = Config()
    exec(compile(CONFIG.read_text(), str(CONFIG), "exec"),
         {"get_config": lambda: c, "__file__": str(CONFIG)})
    return c


def test_by_default_each_student_has_an_account_the_instructor_approves(monkeypatch):
    c = _load(monkeypatch)
    assert c.JupyterHub.authenticator_class == "native"
    assert c.NativeAuthenticator.open_signup is False
    assert c.NativeAuthenticator.minimum_password_length >= 10
    assert Path(c.JupyterHub.template_paths[0], "signup.html").is_file()
    assert c.Authenticator.admin_users == {"instructor"}


def test_native_authenticator_is_bridged_to_jupyterhub_6(monkeypatch, native_authenticator):
    """1.3.0 times its login with the handlers' statsd, which JupyterHub 6 dropped, and is
    rendered with sync=: the config gives it both."""
    _load(monkeypatch)
    handler = native_authenticator()
    handler.statsd.timer("login.authenticate").start().stop(send=False)
    assert handler._render(login_error="no", username="ada", sync=True) == ("no", "ada")


def test_without_native_authenticator_the_config_says_what_to_install(monkeypatch):
    monkeypatch.setitem(sys.modules, "nativeauthenticator", None)
    with pytest.raises(SystemExit, match="needs NativeAuthenticator: .*pip install -r .*"
                                         "deploy/jupyterhub/requirements.txt"):
        _load(monkeypatch)


@pytest.mark.parametrize("password, words", [
    ("", "LABKIT_HUB_PASSWORD is empty"),
    ("   ", "LABKIT_HUB_PASSWORD is empty"),
    ("short1", "has 6 characters: use 12 or more"),
    ("change me: the class password", "is a placeholder"),
    ("my-CHANGEME-password", "is a placeholder"),
])
def test_a_shared_password_that_is_no_password_is_refused(monkeypatch, password, words):
    with pytest.raises(SystemExit, match=words):
        _load(monkeypatch, LABKIT_HUB_AUTH="shared-password", LABKIT_HUB_PASSWORD=password,
              LABKIT_HUB_ADMIN_PASSWORD="a-real-instructor-passphrase")


def test_a_shared_password_is_taken_only_by_name_and_said_so(monkeypatch, capsys):
    c = _load(monkeypatch, LABKIT_HUB_AUTH="shared-password",
              LABKIT_HUB_PASSWORD="blue-motor-42-torque",
              LABKIT_HUB_ADMIN_PASSWORD="gear-ratio-31-backlash")
    assert c.JupyterHub.authenticator_class == "shared-password"
    assert "anyone who knows it can log in under any student's name" in capsys.readouterr().err
    with pytest.raises(SystemExit, match="LABKIT_HUB_ADMIN_PASSWORD is empty"):
        _load(monkeypatch, LABKIT_HUB_AUTH="shared-password",
              LABKIT_HUB_PASSWORD="blue-motor-42-torque")


def test_an_unknown_login_is_named(monkeypatch):
    with pytest.raises(ValueError, match="LABKIT_HUB_AUTH='ldap'.*'native'"):
        _load(monkeypatch, LABKIT_HUB_AUTH="ldap")


def test_the_kubernetes_values_log_students_in_as_themselves():
    values = yaml.safe_load((DEPLOY / "z2jh-values.yaml").read_text())
    hub = values["hub"]
    assert hub["config"]["JupyterHub"]["authenticator_class"] == "native"
    assert hub["config"]["NativeAuthenticator"]["open_signup"] is False
    assert "SharedPasswordAuthenticator" not in hub["config"]
    assert "change me" not in (DEPLOY / "z2jh-values.yaml").read_text().lower().replace(
        '"change me" in value.lower()', "")
    # the hook that refuses a placeholder, if a shared password is chosen, is valid Python
    compile(hub["extraConfig"]["labkit-login"], "labkit-login", "exec")
