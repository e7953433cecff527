"""The lever fit's covariance: s^2 (J^T J)^-1, and no interval where J does not determine one.

Golden values: numpy's inverse of J^T J (the algebra), and a Jacobian with a
nil column (a parameter run to its bound), which must give no interval rather
than one of zero width.
"""

import math

import numpy as np
import pytest

from rig.identify.lever.fit import LeverFit, _covariance


def test_covariance_is_the_inverse_where_determined():
    J = np.random.default_rng(0).standard_normal((50, 3)) * [1.0, 1e3, 1e-3]
    # well-conditioned once scaled: the inverse to round-off (relative 1e-10 is ample)
    np.testing.assert_allclose(_covariance(J, 2.0), 2.0 * np.linalg.inv(J.T @ J), rtol=1e-10)


def test_a_nil_column_has_no_interval():
    J = np.random.default_rng(1).standard_normal((50, 3))
    J[:, 1] *= 1e-13                       # kp run towards 0 in log space
    cov = _covariance(J, 1.0)
    assert np.all(np.isinf(cov[1])) and np.all(np.isinf(cov[:, 1]))
    kept = J[:, [0, 2]]
    # the other two: the inverse of their own block (round-off)
    np.testing.assert_allclose(cov[np.ix_([0, 2], [0, 2])], np.linalg.inv(kept.T @ kept),
                               rtol=1e-10)
    fit = LeverFit(regime="passive", values={"ki": 1.0, "kp": 1e-9, "B": 2.0},
                   log_cov=cov, offsets_N=(0.0,), fitted_N=(), residual_sd_N=(),
                   noise_sd_N=(), lack_of_fit=(), success=True, message="", n_samples=50,
                   n_parameters=3)
    assert fit.interval("kp") is None and math.isinf(fit.log_sd("kp"))
    lo, hi = fit.interval("ki")
    assert lo < 1.0 < hi


@pytest.mark.parametrize("col", [0, 2])
def test_singular_gives_inf_not_zero(col):
    J = np.random.default_rng(2).standard_normal((50, 3))
    J[:, col] = J[:, 1]                    # two parameters the fit cannot tell apart
    cov = _covariance(J, 1.0)
    assert not np.all(np.isfinite(cov)) or np.all(np.diag(cov) > 1e10)
