"""Grids and Monte Carlo studies of a rig command, run on Dask (``rig sweep``, issue 16).

Modules, in the order the data flows:

* :mod:`.spec`: the SPEC (TOML) read and checked: task, fixed options, axes, zips, seeds;
* :mod:`.cells`: the cells (product of the axes times the seeds) and their seeds;
* :mod:`.runner`: Dask (a LocalCluster, or a running cluster by address), a bounded
  window of cells in flight;
* :mod:`.store`: each finished cell committed atomically into DIR/cells/; resume;
* :mod:`.run`: the sweep itself (what is left to run, run it, commit it);
* :mod:`.table`: the rows (pandas; Parquet and CSV);
* :mod:`.summary`: each result against each axis; interval coverage (Clopper-Pearson).

What a cell runs (a rig command, in-process in the worker) is the command
line's business: :mod:`rig.cli.sweep_tasks`; ``rig.sweep`` is the Python entry.
"""

from rig.workflows.sweep.cells import Cell as Cell
from rig.workflows.sweep.cells import cell_seeds as cell_seeds
from rig.workflows.sweep.cells import make_cell as make_cell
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
