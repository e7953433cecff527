"""The studies that ship in studies/ are valid SPECs: read and checked as ``rig sweep`` would.

A shipped study that ``rig sweep`` refuses (a renamed option, a value out of range) would
only be found by whoever runs it for hours; here every value goes through the task's own
option checks (``task.check``: the same preflight as the command, no cells run).
"""

from __future__ import annotations

from pathlib import Path

import pytest

from rig.cli.sweep_tasks import task_for
from rig.workflows.sweep.spec import read_spec

STUDIES = sorted((Path(__file__).resolve().parents[2] / "studies").glob("*.toml"))


def test_there_are_shipped_studies():
    names = {p.name for p in STUDIES}
    assert {"identify-montecarlo.toml", "nonlinear-bias.toml"} <= names


# the nonlinear-bias study's preflight (100 cells) takes seconds: the slow tier's
@pytest.mark.parametrize("path", [pytest.param(p, marks=pytest.mark.slow)
                                  if p.name == "nonlinear-bias.toml" else p for p in STUDIES],
                         ids=lambda p: p.name)
def test_a_shipped_study_passes_the_preflight(path):
    spec = read_spec(str(path))
    task_for(spec).check(spec)
    assert spec.n_cells == spec.n_points * spec.seeds > 0


def test_the_studies_have_the_cells_their_comments_say():
    # The headers state the design (muscles x noise x seeds; variants x strengths x seeds):
    # checked against the parsed SPEC so that the two cannot drift apart.
    mc = read_spec(str(STUDIES[[p.name for p in STUDIES].index("identify-montecarlo.toml")]))
    assert (mc.n_points, mc.seeds, mc.n_cells) == (12, 10, 120)
    nl = read_spec(str(STUDIES[[p.name for p in STUDIES].index("nonlinear-bias.toml")]))
    assert (nl.n_points, nl.seeds, nl.n_cells) == (25, 4, 100)
    assert nl.identify.get("allow-misfit") is True
