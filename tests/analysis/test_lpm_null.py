"""rig.analysis.lpm_null: the table of null_spread's draws is the draws (issue 21, section 3).

The table (rig/analysis/lpm_null_table.py, written by scripts/null_spread_table.py) is a
cache of a seeded computation, not a golden value: each entry must equal
draw_null_spread's result on the same arguments. The values themselves are tested
against the band sum's own variance in tests/identify/test_lof_independent.py.
"""

import pytest

from rig.analysis.lpm import LPM_HALF_WIDTH, NOISE_HALF_WIDTH
from rig.analysis.lpm_null import NULL_SPREAD_MAX_BINS, draw_null_spread, null_spread, spread_bins
from rig.analysis.lpm_null_table import NULL_SPREAD

GRID = sorted({spread_bins(n) for n in range(16, NULL_SPREAD_MAX_BINS + 1)})


def test_the_table_holds_every_size_of_the_grid():
    assert sorted(NULL_SPREAD) == GRID and len(GRID) == 33


@pytest.mark.parametrize("n", [16, 152, 861])
def test_a_table_entry_is_its_draws(n):
    # the same seeded draws and arithmetic; a BLAS that rounds its QR differently moves
    # the last digits only
    assert NULL_SPREAD[n] == pytest.approx(draw_null_spread(n), rel=1e-9)


@pytest.mark.slow
def test_every_table_entry_is_its_draws():
    for n in GRID:
        assert NULL_SPREAD[n] == pytest.approx(draw_null_spread(n), rel=1e-9), n  # as above


def test_other_arguments_are_drawn_not_read():
    n = 152
    assert null_spread(n) == NULL_SPREAD[n]
    other = null_spread(n, half_width=LPM_HALF_WIDTH + 1, noise_half_width=NOISE_HALF_WIDTH)
    assert other == draw_null_spread(n, half_width=LPM_HALF_WIDTH + 1) != NULL_SPREAD[n]
    assert null_spread(100) == draw_null_spread(100)                # off the grid
