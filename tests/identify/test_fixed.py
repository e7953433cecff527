"""The one check of ``fix`` (rig.identify.fixed), used by every method.

Golden values: the paper's unit conversions (1 g/mm = 9.80665 N/m, 1 g = 9.80665 mN).
"""

import math

import pytest

from rig.errors import ParameterError
from rig.identify.fixed import NAMES, check_fix

G = 9.80665


def test_numbers_are_si_and_strings_are_parsed_as_the_cli_does():
    out = check_fix({"beta": 13.05, "ki": "380", "B": "6.4g*s/mm", "kp": 0.0})
    assert out["beta"] == 13.05
    assert out["ki"] == pytest.approx(380 * G, rel=1e-15)       # bare number: g/mm
    assert out["B"] == pytest.approx(6.4 * G, rel=1e-15)
    assert out["kp"] == 0.0                                     # kp may be 0
    assert check_fix({"C": "2.94N"}) == {"C": 2.94}             # an SI suffix: as given
    assert check_fix({"kp": "1010N/m"}) == {"kp": 1010.0}
    assert check_fix({"C": "300"})["C"] == pytest.approx(0.3 * G, rel=1e-15)   # grams weight
    assert check_fix(None) == {}


@pytest.mark.parametrize("fix, match", [
    ({"alpha": 3.0}, "not a muscle parameter"),
    ({"beta": -1.0}, r"fix beta = -1 1/s is out of range"),
    ({"ki": 0.0}, "fix ki = 0 N/m is out of range"),
    ({"kp": -1.0}, ">= 0"),
    ({"beta": math.inf}, "finite"),
    ({"beta": "fast"}, "fix beta = 'fast' is not a number"),
    ({"ki": "-5"}, r"fix ki = '-5' \(-49.0332 N/m\) is out of range"),
    ({"C": True}, "not a number"),
    ({"C": [1.0]}, "not a number"),
    ({n: 1.0 for n in NAMES}, "all five"),
])
def test_bad_fix_is_refused_with_the_entry_named(fix, match):
    with pytest.raises(ParameterError, match=match):
        check_fix(fix)


def test_identify_and_sysid_share_the_check():
    from rig import Load, Muscle
    from rig.identify import identify, synthetic_recording
    m = Muscle.from_paper_units(ki=500, kp=200, B=9, C=1000, beta=40)
    rec = synthetic_recording(m, Load.isometric(), duration_s=4)
    # all five held used to end in an IndexError inside the joint fit
    with pytest.raises(ParameterError, match="all five"):
        identify([rec], fix=m.to_si())
    with pytest.raises(ParameterError, match="fix beta = 'x' is not a number"):
        identify([rec], fix={"beta": "x"})
