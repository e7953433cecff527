"""The stimulus DFT: the factored sum on an even grid is the direct sum, term by term."""

import numpy as np
import pytest

from rig.analysis.dft import CHUNK, _direct_dft, impulse_dft


@pytest.mark.parametrize("f0, df, n", [(1 / 16, 1 / 16, 8000), (0.5, 0.5, 1001), (3.0, 0.25, 7)])
def test_the_even_grid_sum_is_the_direct_sum(f0, df, n):
    rng = np.random.default_rng(4)
    t = np.sort(rng.uniform(-1.0, 16.0, 300))        # off any grid, a negative time too
    f = f0 + df * np.arange(n)
    direct = np.array([np.exp(-2j * np.pi * fk * t).sum() for fk in f[:: max(1, n // 50)]])
    got = impulse_dft(t, f)[:: max(1, n // 50)]
    # both round the phase 2 pi f t (up to ~2e4 rad here) to ~eps x 2e4 per term: 1e-9 abs
    assert np.abs(got - direct).max() < 1e-9


def test_an_uneven_grid_and_few_frequencies_are_summed_directly():
    t = np.array([0.0, 0.1, 0.35, 0.5, 0.9])
    f = np.array([1.0, 2.0, 3.5, 10.0, 11.0])
    expect = np.exp(-2j * np.pi * np.outer(f, t)).sum(axis=1)
    np.testing.assert_allclose(impulse_dft(t, f), expect, rtol=0, atol=1e-13)  # same terms
    many = np.linspace(0.0, 300.0, 3 * CHUNK + 5) ** 1.5       # uneven, several chunks
    np.testing.assert_allclose(impulse_dft(t, many), _direct_dft(t, many), rtol=0, atol=0)
