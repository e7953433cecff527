"""The lab's lever units at the protocols' edge: mm and mN (Aurora DMC, workloopR).

SI inside (m, N, J, W); the JSON and the figures of a protocol give lengths in
mm and forces in mN, converted here only. Work (J) and power (W) stay SI.
"""

from __future__ import annotations

import numpy as np

__all__ = ["MM_PER_M", "MN_PER_N", "mm", "mN"]

#: Millimetres per metre.
MM_PER_M = 1e3
#: Millinewtons per newton.
MN_PER_N = 1e3


def mm(x_m):
    """Length, m -> mm (float for a scalar, array for an array)."""
    out = np.asarray(x_m, dtype=float) * MM_PER_M
    return float(out) if out.ndim == 0 else out


def mN(force_N):
    """Force, N -> mN (float for a scalar, array for an array)."""
    out = np.asarray(force_N, dtype=float) * MN_PER_N
    return float(out) if out.ndim == 0 else out
