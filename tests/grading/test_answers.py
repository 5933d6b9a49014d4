"""What crosses from a student's sandbox to the grader: data, rebuilt by labkit, never code."""

from __future__ import annotations

import json

import control as ct
import numpy as np
import pytest

from labkit.controllers import NPID, PID, Cascade
from labkit.data import load
from labkit.grading import _answers as answers
from labkit.identify import arx, narx, tfest
from labkit.tuning import harmony_search, ziegler_nichols


def _through(value):
    """``value`` as the grader sees it: encoded, printed as JSON, parsed, decoded."""
    return answers.decode(json.loads(json.dumps(answers.encode(value))))


@pytest.fixture(scope="module")
def halves():
    return load("pmdc_prbs").split(0.7)


def test_numbers_arrays_and_containers_arrive_exactly():
    for value in (None, True, 3, -2.5, float("inf"), 1 + 2j, "text", (1, [2.0, {"k": None}])):
        assert _through(value) == value
    assert np.isnan(_through(float("nan")))
    for array in (np.arange(6.0).reshape(2, 3), np.array([1, 2], dtype=np.int32),
                  np.array([True, False]), np.array([1j, 2.0])):
        back = _through(array)
        assert back.dtype == array.dtype and np.array_equal(back, array)
    assert isinstance(_through(np.float64(1.5)), float)


def test_labkit_and_control_objects_are_rebuilt_from_their_numbers(halves):
    est, val = halves
    g = _through(ct.tf([2.0], [1.0, 3.0]))
    assert isinstance(g, ct.TransferFunction) and ct.dcgain(g) == pytest.approx(2 / 3)
    cascade = Cascade(NPID(4.0, kd=0.05, w1=4.0, e_max=1.0, N=50.0, Ts=1e-3),
                      PID(2.0, 20.0, N=200.0, Ts=1e-3, u_min=-5.0, u_max=5.0))
    assert _through(cascade) == cascade
    assert _through(ziegler_nichols(1.1, 0.14)) == ziegler_nichols(1.1, 0.14)
    for model in (arx(est, 2, 2, 1), tfest(est, poles=2), narx(est, ny=1, nu=1, degree=2)):
        back = _through(model)
        assert type(back) is type(model)
        assert np.allclose(back.simulate(val), model.simulate(val))
    result = harmony_search(lambda X: np.sum(X ** 2, axis=1), [(-1, 1)], improvisations=20)
    back = _through(result)
    assert back.method == "harmony_search" and back.settings["improvisations"] == 20
    data = _through(val)
    assert np.array_equal(data.y, val.y) and data.units == val.units


class _Model:
    """A student's own "model": its code must not reach the grader."""

    def simulate(self, data):
        return data.y


def test_code_never_crosses():
    fake = _through(_Model())
    assert isinstance(fake, answers.Unreadable) and not hasattr(fake, "simulate")
    assert "_Model" in repr(fake)
    fn = _through(lambda x: x)
    assert isinstance(fn, answers.FunctionAnswer)
    with pytest.raises(TypeError, match="ran in the student's sandbox"):
        fn(1.0)
    # a subclass of a known type is not that type: it could override anything
    class Sneaky(list):
        pass
    assert isinstance(_through(Sneaky([1])), answers.Unreadable)


def test_forged_encodings_are_refused_or_rebuilt_by_the_constructors():
    # a labkit class the grader does not rebuild, or parameters its constructor refuses
    assert isinstance(answers.decode({"t": "labkit", "class": "os.system", "fields": {}}),
                      answers.Unreadable)
    bad = answers.decode({"t": "labkit", "class": "PID",
                          "fields": {"kp": {"t": "float", "v": "nan"}}})
    assert isinstance(bad, answers.Unreadable) and "not valid" in bad.why
    # an array whose bytes do not match its shape, or one too large to rebuild
    with pytest.raises(answers.AnswerError):
        answers.decode({"t": "array", "dtype": "<f8", "shape": [3], "b64": "AAAA"})
    with pytest.raises(answers.AnswerError):
        answers.decode({"t": "array", "dtype": "<f8", "shape": [10**9], "b64": ""})
    with pytest.raises(answers.AnswerError):
        answers.decode({"t": "array", "dtype": "|O", "shape": [1], "b64": ""})
    with pytest.raises(answers.AnswerError):
        answers.decode({"t": "pickle", "v": "gASVAAAAAAAAAACMAm9zlIwGc3lzdGVtlJOULg=="})
    # a model of absurd order is not rebuilt (the grader would spend its time on it)
    huge = answers.encode(arx(load("pmdc_prbs"), 2, 2, 1))
    huge["fields"]["a"] = answers.encode(np.r_[1.0, np.zeros(500)])
    assert isinstance(answers.decode(huge), answers.Unreadable)


def test_free_names_are_the_answers_a_check_reads():
    source = ("import math\nfrom labkit.grading import check_gains\n"
              "_m = helper(1)\n_ok = all(math.isfinite(v) for v in (Ku, Tu))\n"
              "check_gains('q3', zn_gains, [f(x) for x in y], what=lambda q: q)\n")
    assert sorted(answers.free_names(source)) == ["Ku", "Tu", "f", "helper", "y", "zn_gains"]


def test_a_function_answer_reads_its_calls_in_order_and_names_the_missing_ones():
    stand_in = answers.FunctionAnswer("kn")
    with pytest.raises(answers.CallsNeeded):
        stand_in.call_each([(1.0,), (2.0,)])
    assert stand_in.needed == [(1.0,), (2.0,)]
    done = answers.FunctionAnswer("kn", {answers.call_key((1.0,)): (3.0, "")})
    got = done.call_each([(1.0,), (2.0,)])
    assert got[0] == (3.0, "") and got[1] == (None, answers.NOT_CALLED)
