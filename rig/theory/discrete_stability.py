"""Stability bound of one node under each integrator the exact map covers.

The node-mass rule of rig.model.builder.node_masses keeps every node a margin inside
these bounds; tests/test_discrete_map.py checks the bounds against the
spectral radius of the full maps (rig.theory.discrete_map) and the engine.
"""

from __future__ import annotations

import numpy as np

from rig.theory.discrete_map import MAPPED_INTEGRATORS
from rig.errors import ParameterError, check_range


def min_stable_node_mass(k: float, c: float, dt: float, integrator: str) -> float:
    """Lightest mass of one node (stiffness k, damping c) that ``integrator`` carries, kg.

    A single node m q'' + c q' + k q = 0 (exactly the isometric network, whose
    activation pole is separate). Semi-implicit Euler with explicit damping
    has the step matrix [[1 - w, h(1 - a)], [-w/h, 1 - a]], w = k h^2/m,
    a = c h/m: trace 2 - w - a, determinant 1 - a. Jury's conditions
    (|det| < 1, 1 - tr + det > 0, 1 + tr + det > 0) give w > 0, 0 < a < 2 and
    w + 2a < 4, i.e. m > k h^2/4 + c h/2 (euler). ``implicitfast``/``implicit``
    are the same update with m -> m + c h, so m > k h^2/4 - c h/2 (and m > 0).
    RK4 has no short closed form: the bound is found by bisection on the
    spectral radius of its map (to 1e-12 relative).

    Returns
    -------
    float
        The bound, kg (0 when any positive mass is stable).
    """
    k = check_range("k", k, "N/m", low=0.0, low_inclusive=True)
    c = check_range("c", c, "N*s/m", low=0.0, low_inclusive=True)
    h = check_range("dt", dt, "s", low=0.0)
    if integrator == "euler":
        return k * h * h / 4.0 + c * h / 2.0
    if integrator in ("implicitfast", "implicit"):
        return max(0.0, k * h * h / 4.0 - c * h / 2.0)
    if integrator != "rk4":
        raise ParameterError(f"integrator = {integrator!r} has no exact map here; allowed: "
                             f"{', '.join(MAPPED_INTEGRATORS)}")

    def radius(m: float) -> float:
        # RK4's amplification R(y) = 1 + y + y^2/2 + y^3/6 + y^4/24 at y = h*lambda for
        # the node's nonzero eigenvalues (lambda = 0, k = 0, is marginal in any method)
        lam = np.roots([m, c, k])
        y = h * lam[np.abs(lam) > 0]
        return float(np.max(np.abs(1 + y + y**2 / 2 + y**3 / 6 + y**4 / 24), initial=0.0))

    hi = k * h * h + c * h + 1e-300
    while radius(hi) >= 1.0:
        hi *= 2.0
    lo = hi / 2.0
    while radius(lo) < 1.0 and lo > 1e-300:
        lo /= 2.0
    if lo <= 1e-300:
        return 0.0
    while hi - lo > 1e-12 * hi:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if radius(mid) < 1.0 else (mid, hi)
    return hi
