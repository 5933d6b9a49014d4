"""The rig's ``*_test`` methods are made from the experiment builders: one set of settings and
defaults (issue 28; before, ``Rig.prbs_test`` held 0.05 s against the builder's 0.1 s, around
0 V against 6 V, and ``Rig.relay_test`` had no hysteresis and no bias against 3 and 6).

Most checks need no board: a generated method builds its experiment and hands it to
``self.run``, so a stand-in with a ``run`` shows what it would run.
"""

from __future__ import annotations

import inspect

import pytest

from labkit.controllers import PID
from labkit.rig import Rig, connect
from labkit.rig import experiments as ex
from labkit.rig import protocol as p
from labkit.sources import Source

BUILDERS = {kind: getattr(ex, kind) for kind in ex.KINDS}
EXTRAS = [inspect.Parameter(name, inspect.Parameter.KEYWORD_ONLY, default=None)
          for name in ("path", "live")]


class Host:
    """A stand-in for a Rig: ``run`` keeps what it was given."""

    def __init__(self) -> None:
        self.runs: list[tuple] = []

    def run(self, experiment, *, path=None, live=None):
        self.runs.append((experiment, path, live))
        return experiment


def _method(kind: str):
    return getattr(Rig, f"{kind}_test")


@pytest.mark.parametrize("kind", ex.KINDS)
def test_each_method_has_its_builders_parameters_and_defaults_then_path_and_live(kind):
    builder = BUILDERS[kind]
    params = list(inspect.signature(_method(kind)).parameters.values())
    assert params[0].name == "self"
    # Parameter objects compare name, kind, default and annotation: the builder's, exactly
    assert params[1:] == [*inspect.signature(builder).parameters.values(), *EXTRAS]
    # and the same as the sources' experiments (one generator for both)
    assert inspect.signature(_method(kind)) == inspect.signature(getattr(Source, kind))
    assert _method(kind).__name__ == ex.Experiment(kind, {"experiment": kind}).name


def test_the_defaults_are_the_course_experiments_not_the_old_rig_ones():
    sig = {kind: inspect.signature(_method(kind)).parameters for kind in ex.KINDS}
    assert [sig["prbs"][k].default for k in ("hold", "offset", "seed", "levels")] == \
        [0.1, 6.0, 2, 7]
    assert [sig["relay"][k].default for k in ("hysteresis", "bias")] == [3.0, 6.0]
    host = Host()
    for kind in ("step", "prbs", "relay", "sine_sweep"):
        assert _method(kind)(host) == BUILDERS[kind]()  # no settings: the builder's defaults
    pid = PID(1.0, 2.0)
    assert Rig.closed_loop_test(host, pid, 150.0, 0.5) == ex.closed_loop(pid, 150.0, 0.5)


def test_settings_reach_the_builder_and_path_and_live_reach_run(tmp_path):
    host, live = Host(), print
    got = Rig.prbs_test(host, 3.0, 4.0, hold=0.05, offset=6.0, levels=2,
                        path=tmp_path / "p.csv", live=live)
    assert got == ex.prbs(3.0, 4.0, hold=0.05, offset=6.0, levels=2)
    assert host.runs == [(got, tmp_path / "p.csv", live)]
    assert Rig.relay_test(host, duration=0.5, bias=5.0) == ex.relay(duration=0.5, bias=5.0)


def test_a_changed_builder_default_reaches_the_method():
    """The method's defaults are read from the builder, not copied: a builder with other
    defaults makes a method with those (its signature and what it runs)."""

    def step(amplitude: float = 7.5, duration: float = 0.25, *, pre: float = 0.0,
             decimation: int = 2) -> ex.Experiment:
        """A shorter step.

        Parameters
        ----------
        amplitude, duration, pre, decimation
            As for :func:`labkit.rig.experiments.step`.

        Returns
        -------
        Experiment
        """
        return ex.step(amplitude, duration, pre=pre, decimation=decimation)

    method = ex.experiment_method(step, "step_test", intro="Here.", path="A file.",
                                  returns="Dataset", raises="RigError\n    Sometimes.")
    assert inspect.signature(method) == inspect.signature(Rig.step_test).replace(
        parameters=[inspect.signature(Rig.step_test).parameters["self"],
                    *inspect.signature(step).parameters.values(), *EXTRAS])
    assert inspect.signature(method) != inspect.signature(Rig.step_test)
    assert method(Host()).settings == {"experiment": "step", "amplitude": 7.5,
                                       "duration": 0.25, "pre": 0.0, "decimation": 2}


@pytest.mark.parametrize("kind", ex.KINDS)
def test_each_method_documents_every_parameter_and_what_it_returns(kind):
    doc = inspect.getdoc(_method(kind))
    summary = inspect.getdoc(BUILDERS[kind]).split("\n\n")[0]
    assert doc.startswith(summary + "\n\n")
    params = doc.split("Parameters\n----------\n")[1].split("\n\nReturns")[0]
    named = {n.strip() for line in params.splitlines() if not line.startswith(" ")
             for n in line.split(" : ")[0].split(",")}
    assert named == set(inspect.signature(_method(kind)).parameters) - {"self"}
    assert "Returns\n-------\nDataset\n" in doc
    assert all(f"\n{e}\n" in doc for e in ("RigError", "ValueError", "TypeError"))
    assert doc.count("\nValueError\n") == 1  # the host's reasons merged with the builder's


def test_a_wrong_keyword_is_a_type_error_that_names_it_and_what_it_could_be():
    host = Host()
    with pytest.raises(TypeError, match=r"Host\.prbs_test\(\) got an unexpected keyword "
                                        r"argument 'hold_s' \(did you mean 'hold'\?\).*"
                                        r"level, duration, hold, offset"):
        Rig.prbs_test(host, 3.0, 4.0, hold_s=0.05)
    # the simulated relay's name for the reference is not the rig's: no guess, the list
    with pytest.raises(TypeError, match=r"'setpoint'; its settings are amplitude, "
                                        r"reference, duration, hysteresis, bias"):
        Rig.relay_test(host, setpoint=200.0)
    with pytest.raises(TypeError, match=r"Host\.step_test\(\): too many positional"):
        Rig.step_test(host, 6.0, 1.0, 0.1)  # pre is keyword-only
    with pytest.raises(TypeError, match=r"multiple values for argument 'amplitude'"):
        Rig.step_test(host, 6.0, amplitude=3.0)
    with pytest.raises(TypeError, match=r"missing a required argument: 'duration'"):
        Rig.closed_loop_test(host, PID(1.0), 100.0)
    with pytest.raises(ValueError, match=r"prbs: hold must be > 0"):
        Rig.prbs_test(host, hold=0.0)
    assert host.runs == []  # nothing was run


def test_on_a_rig_a_wrong_keyword_sends_nothing_and_the_rig_goes_on():
    with connect("virtual", speed=5) as rig:
        with pytest.raises(TypeError, match=r"Rig\.relay_test\(\) got an unexpected keyword "
                                            r"argument 'hysterisis' \(did you mean "
                                            r"'hysteresis'\?\)"):
            rig.relay_test(3.0, 200.0, 0.2, hysterisis=3.0)
        assert rig.board.mode == p.MODE_OFF and rig.board.applied == 0.0
        data = rig.step_test(3.0, 0.05, pre=0.01)
        assert len(data) == 51 and data.rig["experiment"] == ex.step(3.0, 0.05,
                                                                     pre=0.01).settings
