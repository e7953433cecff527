"""rig.analysis.lpm_null: the table of null_spread's draws is the draws (issue 21, section 3).

The table (rig/analysis/lpm_null_table.py, written by scripts/null_spread_table.py) is a
cache of a seeded computation, not a golden value: each entry must equal
draw_null_spread's result on the same arguments. The values themselves are tested
against the band sum's own variance in tests/identify/test_lof_independent.py.
"""

import pytest

from rig.analysis.lpm import LPM_HALF_WIDTH, NOISE_HALF_WIDTH
from rig.analysis.lpm_null import NULL_SPREAD_MAX_BINS, draw_null_spread, spread_bins
from rig.analysis.lpm_null_table import NULL_SPREAD

GRID = sorted({spread_bins(n) for n in range(16, NULL_SPREAD_MAX_BINS + 1)})


def test_the_table_holds_every_size_of_the_grid():
    assert sorted(NULL_SPREAD) == GRID and len(GRID) == 33


@pytest.mark.parametrize("n", [861, 4096])
def test_a_table_entry_is_its_draws(n):
    # the same seeded draws and arithmetic; a BLAS that rounds its QR differently moves
    # the last digits only
    assert NULL_SPREAD[n] == pytest.approx(draw_null_spread(n), rel=1e-9)


@pytest.mark.slow
@pytest.mark.parametrize("n", [32, 76, 181, 431, 1218, 2896])
def test_more_table_entries_are_their_draws(n):
    # a change to the estimator or the draws moves every entry: a spread of sizes catches
    # it without the 30 s of drawing all 33 (the script does that)
    assert NULL_SPREAD[n] == pytest.approx(draw_null_spread(n), rel=1e-9)   # as above


def test_other_arguments_are_drawn_not_read(monkeypatch):
    import rig.analysis.lpm_null as ln
    drawn = []
    monkeypatch.setattr(ln, "draw_null_spread", lambda *a: drawn.append(a) or -1.0)
    ln.null_spread.cache_clear()
    try:
        assert ln.null_spread(152) == NULL_SPREAD[152] and not drawn
        assert ln.null_spread(152, LPM_HALF_WIDTH + 1, NOISE_HALF_WIDTH) == -1.0
        assert ln.null_spread(100) == -1.0                          # off the grid
        assert ln.null_spread(152, seed=1) == -1.0
        assert [d[0] for d in drawn] == [152, 100, 152]
    finally:
        ln.null_spread.cache_clear()
