"""The Eq. (8) form's shared pieces (rig.analysis.eq8): the linear start and the rates.

Golden values from the algebra of ``b0 / (s**2 + a1 s + a0)`` with
``a1 = alpha + beta``, ``a0 = alpha beta``, ``b0 = G0 a0``.
"""

import numpy as np
import pytest

from rig.analysis.eq8 import RATE_ORDER, rates_from_qp, sanathanan_koerner, second_order_response
from rig.analysis.fitting import fit_second_order


@pytest.mark.parametrize("alpha, beta", [(35.0, 13.0), (13.0, 13.0), (300.0, 2.0)])
def test_linear_start_is_exact_on_noise_free_eq8(alpha, beta):
    f = np.linspace(0.5, 50.0, 80)
    H = second_order_response(f, 0.05, alpha, beta)
    lin = sanathanan_koerner(2j * np.pi * f, H, np.ones(f.size), 4)
    assert lin.finite
    # tolerance: a 3-column least squares in double precision
    assert lin.a1 == pytest.approx(alpha + beta, rel=1e-9)
    assert lin.a0 == pytest.approx(alpha * beta, rel=1e-9)
    assert lin.b0 / lin.a0 == pytest.approx(0.05, rel=1e-9)


def test_rates_ascending_and_complex_pair():
    assert RATE_ORDER == "ascending"
    slow, fast, cplx = rates_from_qp(300.0 + 2.0, 600.0)
    assert (slow, fast, cplx) == (pytest.approx(2.0, rel=1e-14), 300.0, False)
    # q**2 < 4p: a complex pair, reported as the repeated rate q/2
    assert rates_from_qp(10.0, 30.0) == (5.0, 5.0, True)
    assert rates_from_qp(10.0, 25.0) == (5.0, 5.0, False)          # a true double root


def test_fit_second_order_keeps_the_same_order():
    f = np.linspace(0.5, 50.0, 100)
    fit = fit_second_order(f, second_order_response(f, 0.05, 35.0, 13.0))
    assert fit.rates_per_s[0] < fit.rates_per_s[1]
