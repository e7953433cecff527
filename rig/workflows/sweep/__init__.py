"""Grids and Monte Carlo studies, run on Dask: a SPEC (``rig sweep``) or a Python function.

Modules, in the order the data flows:

* :mod:`.spec`: the SPEC (TOML) read and checked: task, fixed options, axes, zips, seeds;
* :mod:`.function`: a sweep of a Python function (``rig.sweep(func, axes=...)``);
* :mod:`.cells`: the cells (product of the axes times the seeds) and their seeds;
* :mod:`.calls`: what a cell runs in a worker: one library call with Python values;
* :mod:`.runner`: Dask (a local SubprocessCluster, or a running cluster by address),
  a bounded window of cells in flight;
* :mod:`.store`: each finished cell committed atomically into DIR/cells/; resume;
* :mod:`.run`: the sweep itself (what is left to run, run it, commit it);
* :mod:`.table`: the rows (pandas; Parquet and CSV);
* :mod:`.summary`: each result against each axis; interval coverage (Clopper-Pearson);
* :mod:`.plot`: a table's result against an axis, and coverage, drawn on an Axes.

A SPEC's option words are a command's options: :mod:`rig.cli.sweep_tasks`
parses them once, with the command's own parser, into the Python values each
cell's call gets; ``rig.sweep`` (:func:`rig.cli.sweep.sweep`) takes a SPEC or
a function.
"""

from rig.workflows.sweep.cells import Cell as Cell
from rig.workflows.sweep.cells import cell_seeds as cell_seeds
from rig.workflows.sweep.cells import make_cell as make_cell
from rig.workflows.sweep.function import sweep as sweep
from rig.workflows.sweep.run import Outcome as Outcome
from rig.workflows.sweep.run import Progress as Progress
from rig.workflows.sweep.run import Task as Task
from rig.workflows.sweep.run import run_sweep as run_sweep
from rig.workflows.sweep.spec import MAX_CELLS as MAX_CELLS
from rig.workflows.sweep.spec import Axis as Axis
from rig.workflows.sweep.spec import Spec as Spec
from rig.workflows.sweep.spec import parse_spec as parse_spec
from rig.workflows.sweep.spec import read_spec as read_spec
from rig.workflows.sweep.store import CellStore as CellStore
from rig.workflows.sweep.summary import clopper_pearson as clopper_pearson
from rig.workflows.sweep.summary import summarise as summarise
from rig.workflows.sweep.table import frame as frame
