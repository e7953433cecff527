"""The edges issue 21's hostile audit found at identify's door and in its inputs (section 4).

Each case is refused before any work with a ParameterError (a ValueError) or a TypeError
whose one line names the Python argument, its value and what is allowed; none reaches a
traceback from inside the fit.
"""


import math

import numpy as np
import pytest

from rig import Load
from rig.analysis.api import fit_eq8
from rig.errors import ParameterError
from rig.identify import identify
from rig.identify.api import check_options
from rig.identify.fixed import check_fix
from rig.io.input_recording import InputRecording

ISO = Load(ke=math.inf)



# --------------------------------------------------------------------------- booleans

@pytest.mark.parametrize("value", ["no", "False", 0, 1, None, 0.0])
def test_allow_misfit_is_a_boolean(value):
    """allow_misfit="no" was truthy and answered a misfit with ok=True."""
    with pytest.raises(ParameterError, match=r"allow_misfit = .* allowed: True or False"):
        identify([], allow_misfit=value)


@pytest.mark.parametrize("value", [True, False, np.bool_(True)])
def test_allow_misfit_takes_true_and_false(value):
    check_options(allow_misfit=value)


def test_nthread_is_not_a_boolean():
    """True is an int to Python, not a thread count."""
    with pytest.raises(ParameterError, match=r"nthread = True"):
        check_options(nthread=True)


# --------------------------------------------------------------------------- the door

def test_fit_eq8_names_its_response():
    with pytest.raises(ParameterError, match=r"response = None .* allowed: a rig "
                                             r"FrequencyResponse"):
        fit_eq8(None)


@pytest.mark.parametrize("inputs, found", [
    (None, r"inputs = None is a NoneType"),
    (3, r"inputs = 3 is a int"),
    ("a.csv", r"inputs = 'a.csv' is a path; read files with rig.identify.load_inputs"),
])
def test_identify_names_inputs_that_are_no_recordings(inputs, found):
    with pytest.raises(ParameterError, match=found) as err:
        identify(inputs)
    assert err.value.arguments == ("inputs",)


def test_fix_takes_the_command_lines_name_value_form():
    """fix="beta=13.05" is --fix beta=13.05: values as strings, in the paper's units."""
    assert check_fix("beta=13.05") == {"beta": 13.05}          # 1/s in both unit systems
    # ki 380 g/mm = 380 * 9.80665 N/m (g weight per mm), exactly as --fix ki=380
    assert check_fix(" beta=13.05, ki=380 ") == check_fix({"beta": "13.05", "ki": "380"})
    assert check_fix(" beta=13.05, ki=380 ")["ki"] == pytest.approx(380 * 9.80665, rel=1e-15)
    assert check_options(fix="kp=0") == {"kp": 0.0}


@pytest.mark.parametrize("fix, found", [
    ("beta", r"fix = 'beta': 'beta' is not NAME=VALUE"),
    ("beta=", r"'beta=' is not NAME=VALUE"),
    ("beta=1, beta=2", r"beta is held twice"),
    ("alpha=3", r"'alpha' is not a muscle parameter"),
    ([("beta", 13.05)], r"fix = \[\('beta', 13.05\)\] is a list; allowed: a dict"),
    (13.05, r"fix = 13.05 is a float"),
])
def test_a_bad_fix_is_named(fix, found):
    with pytest.raises(ParameterError, match=found):
        check_options(fix=fix)


@pytest.mark.parametrize("kw, found", [
    ({"f_max_hz": "x"}, r"f_max_hz = 'x' is not a number"),
    ({"f_max_hz": -5.0}, r"f_max_hz = -5 Hz is out of range"),
    ({"f_max_hz": True}, r"f_max_hz = True is not a number"),
    ({"progress": 3}, r"progress = 3 is not callable"),
])
def test_other_arguments_are_checked_at_the_door(kw, found):
    with pytest.raises(ParameterError, match=found) as err:
        identify([], **kw)
    assert err.value.arguments == tuple(kw)


FORCE = np.zeros(4000)          # 4 s at 1 kHz, N


@pytest.mark.parametrize("args, kw, found, named", [
    ((1000.0, FORCE, [0.5], ISO), {}, r"fs_hz is a ndarray, not one number; allowed: a "
     r"rate > 0 Hz \(the arguments are from_arrays\(force_N, fs_hz", "fs_hz"),
    ((FORCE, 1000.0, ISO, [0.5]), {}, r"load = \[0.5\] must be a rig.Load .*\(the arguments "
     r"are from_arrays", "load"),
    ((FORCE, 1000.0, [0.5], ISO), {"name": None}, r"name = None must be a string", "name"),
    ((FORCE, 1000.0, [0.5], ISO), {"meta": [1]}, r"meta = \[1\] is a list; allowed: None "
     r"or a dict", "meta"),
    ((None, 1000.0, [0.5], ISO), {}, r"force_N must be a 1-D array of forces in N; got one "
     r"NoneType \(None\)", None),
    ((FORCE, 1000.0, 0.5, ISO), {}, r"stimulus_times_s must be a 1-D array of times in s; "
     r"got one float \(0.5\)", None),
])
def test_from_arrays_names_a_misplaced_or_mistyped_argument(args, kw, found, named):
    with pytest.raises(ParameterError, match=found) as err:
        InputRecording.from_arrays(*args, **kw)
    if named is not None:
        assert err.value.arguments == (named,)
