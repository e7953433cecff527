"""The cells of a sweep: the product of its axes times its seeds, each with its own seeds.

Cell ``i`` is point ``i // seeds`` (a mixed-radix index over the axes, the
first axis slowest) repeated ``rep = i % seeds``. Its seeds come from
``numpy.random.SeedSequence(entropy=SPEC seed, spawn_key=(point, rep))``:
they depend only on the SPEC and the cell's index, never on which worker runs
it or when, so the table is the same with one worker or a cluster. Adding
seeds to a SPEC keeps the seeds of the repeats it already had.

Cells are made one at a time from the index (a million-cell SPEC needs no
million-cell list).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rig.workflows.sweep.spec import Spec

#: Seeds the commands take (``--seed``) are integers >= 0 and <= 2**63 - 1.
SEED_BITS = 63


@dataclass(frozen=True)
class Cell:
    """One cell: its index, point, repeat, the axis options it sets, and its seeds.

    ``options`` maps each axis option to its value at this point (text, a list
    of texts for a repeated option, or a bool for a flag); ``seeds`` holds
    ``n_streams`` integers in [0, 2**63): the task uses them in order (a
    response's ``--seed``; an identify cell's recordings, then identify's own).
    """

    index: int
    point: int
    rep: int
    options: dict
    seeds: tuple[int, ...]


def cell_seeds(entropy: int, point: int, rep: int, n: int) -> tuple[int, ...]:
    """``n`` seeds of one cell, from SeedSequence(entropy, spawn_key=(point, rep))."""
    ss = np.random.SeedSequence(entropy=int(entropy), spawn_key=(int(point), int(rep)))
    words = ss.generate_state(max(1, n), dtype=np.uint64)
    return tuple(int(w >> np.uint64(64 - SEED_BITS)) for w in words[:n])


def point_options(spec: Spec, point: int) -> dict:
    """The axis options at one point (mixed radix, first axis slowest)."""
    if not 0 <= point < spec.n_points:
        raise IndexError(f"point {point} is outside 0..{spec.n_points - 1}")
    out = {}
    rest = point
    sizes = [len(a) for a in spec.axes]
    for k, axis in enumerate(spec.axes):
        stride = int(np.prod(sizes[k + 1:], dtype=np.int64)) if k + 1 < len(sizes) else 1
        j, rest = divmod(rest, stride)
        out.update(zip(axis.options, axis.values[j]))
    return out


def point_label(spec: Spec, point: int) -> str:
    """``"C=300, beta=10"`` (the axis options of a point, for messages)."""
    opts = point_options(spec, point)
    return ", ".join(f"{k}={v}" for k, v in opts.items()) or "(no axes)"


def make_cell(spec: Spec, index: int, n_streams: int) -> Cell:
    """Cell ``index`` of a SPEC with ``n_streams`` seeds (0 for a task without seeds)."""
    if not 0 <= index < spec.n_cells:
        raise IndexError(f"cell {index} is outside 0..{spec.n_cells - 1}")
    point, rep = divmod(index, spec.seeds)
    seeds = cell_seeds(spec.seed, point, rep, n_streams) if n_streams else ()
    return Cell(index, point, rep, point_options(spec, point), seeds)
