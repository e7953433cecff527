"""The paper's straight-line method and the exact Eq. (9) fit (rig.analysis.paper_way).

Golden values come from the paper's algebra: points generated from Eq. (9)
for a known muscle, and the weak-spring line's known bias.
"""

import math

import numpy as np
import pytest

from rig.analysis.paper_way import eq9_alpha, fit_eq9, paper_line_method
from rig.errors import ParameterError

B, KP, KI = 4.1, 90.0, 220.0          # the paper's Fig. 2 muscle, g*s/mm and g/mm


def test_line_on_eq10_points_gives_the_muscle_back():
    # alpha = (kp + ke)/B exactly (Eq. 10), isometric alpha = (kp + ki)/B (Eq. 11)
    ke = np.array([5.0, 12.0, 20.0, 33.0])
    r = paper_line_method(ke, (KP + ke) / B, (KP + KI) / B)
    # tolerance: a 4-point least-squares line in double precision
    assert r.B == pytest.approx(B, rel=1e-12)
    assert r.kp == pytest.approx(KP, rel=1e-12)
    assert r.ki == pytest.approx(KI, rel=1e-12)
    assert r.k == pytest.approx(KP * KI / (KP + KI), rel=1e-12)       # Eq. (16)
    assert r.line.r == pytest.approx(1.0, abs=1e-12)


def test_line_on_eq9_points_is_biased_high_in_B():
    # Eq. (9)'s slope at ke -> 0 is ki**2/((ki + ke)**2 B) < 1/B: B from the line is too large
    ke = np.array([5.0, 10.0, 20.0, 40.0, 66.0])
    r = paper_line_method(ke, eq9_alpha(B, KP, KI, ke), (KP + KI) / B)
    assert r.B > B


def test_eq9_limits():
    # Eq. (10) slope at ke -> 0, Eq. (11) at ke = inf, Eq. (12) at ke = ki
    assert eq9_alpha(B, KP, KI, [0.0])[0] == pytest.approx(KP / B, rel=1e-15)
    assert eq9_alpha(B, KP, KI, [math.inf])[0] == pytest.approx((KP + KI) / B, rel=1e-15)
    assert eq9_alpha(B, KP, KI, [KI])[0] == pytest.approx((KP + KI / 2) / B, rel=1e-15)


def test_fit_eq9_recovers_the_muscle_from_exact_points():
    ke = np.array([10.0, 30.0, 66.0, 150.0, 400.0, math.inf])
    ex = fit_eq9(ke, eq9_alpha(B, KP, KI, ke), (5.0, 50.0, 200.0))
    # tolerance: Levenberg-Marquardt to xtol 1e-14 on noise-free points
    for name, v in (("B", B), ("kp", KP), ("ki", KI)):
        assert ex[name] == pytest.approx(v, rel=1e-8)
    assert ex["rms_rel_residual"] < 1e-10


def test_line_refuses_two_points():
    with pytest.raises(ParameterError, match="at least 3 points"):
        paper_line_method([1.0, 2.0], [1.0, 2.0], 5.0)
