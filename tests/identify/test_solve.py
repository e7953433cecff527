"""rig.identify.methods.residual.solve: scipy's least_squares, success only when it converged.

The hand-written Levenberg-Marquardt it replaced reported success when no trial step
lowered the cost, whatever the reason. These problems have known answers: Rosenbrock's
valley (minimum at (1, 1), cost 0) and an inconsistent pair (minimum at 0, cost 2).
"""

import numpy as np
import pytest

from rig.identify.methods.residual import solve


def rosenbrock(x):
    return np.array([10.0 * (x[1] - x[0] ** 2), 1.0 - x[0]])


STEPS = np.full(2, 1e-7)


def test_converges_to_the_known_minimum():
    sol = solve(rosenbrock, np.array([-1.2, 1.0]), STEPS)
    assert sol.success
    # forward differences of step 1e-7 limit the Jacobian to ~1e-7 relative: the minimum
    # is found to about that
    np.testing.assert_allclose(sol.x, [1.0, 1.0], atol=1e-6)
    assert sol.jac.shape == (2, 2) and sol.nfev > 0


@pytest.mark.parametrize("cap", [{"max_iter": 1}, {"max_iter": 3}, {"max_nfev": 6}])
def test_a_cap_reached_far_from_the_minimum_is_not_success(cap):
    sol = solve(rosenbrock, np.array([-1.2, 1.0]), STEPS, **cap)
    assert not sol.success, sol.message
    assert np.linalg.norm(sol.x - 1.0) > 0.1          # it is still far away


def test_a_minimum_with_a_residual_left_is_converged():
    sol = solve(lambda x: np.array([x[0] - 1.0, x[0] + 1.0]), np.array([5.0]), np.array([1e-7]))
    assert sol.success and abs(sol.x[0]) < 1e-6 and float(sol.fun @ sol.fun) == pytest.approx(2.0)


def test_a_model_that_fails_at_the_start_is_not_success():
    sol = solve(lambda x: np.array([np.nan, x[0]]), np.array([1.0]), np.array([1e-7]))
    assert not sol.success and "non-finite" in sol.message
