"""The polynomial force laws of the variants: where they keep their sign, their steepest slope.

MuJoCo's tendon stiffness and damping polynomials (docs/nonlinear-variants.md)
are ``f(z) = a z + b z^2 + c z^3`` for a spring and ``a z + b z|z| + c z^3`` for
a dashpot. An element whose ``z f(z)`` turns negative within the range a run
reaches pushes the wrong way or injects energy: :func:`sign_loss` finds where,
:func:`max_tangent` the stiffest slope (the step's stability), both in any
consistent units (SI in the rig).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["max_tangent", "poly", "positive_roots", "sign_loss"]


def sign_loss(a: float, b: float, c: float, lo: float, hi: float, *,
              odd: bool = False) -> float | None:
    """Where z f(z) < 0 first happens within [lo, hi], or None.

    ``f(z) = a z + b z^2 + c z^3`` (a spring; z f = z^2 (a + b z + c z^2)) or,
    with ``odd``, ``a z + b z|z| + c z^3`` (a dashpot; z f = z^2 (a + b|z| +
    c z^2)). The sign is lost where q = a + b z + c z^2 (z -> |z| when odd)
    is negative; the returned z is the root of q nearest to 0 on the side where
    the loss happens (or the range's end, when q < 0 right up to it).
    """
    lo, hi = min(lo, 0.0), max(hi, 0.0)
    found = []
    for side_end in (hi, lo):
        if side_end == 0.0:
            continue
        sign = 1.0 if side_end > 0 else -1.0
        bs = b if odd else b * sign          # q along s = |z| on this side
        end = abs(side_end)
        # q(s) = a + bs s + c s^2 on [0, end]; its minimum is at an end or the vertex
        cands = [0.0, end]
        if c > 0 and 0.0 < -bs / (2 * c) < end:
            cands.append(-bs / (2 * c))
        if min(a + bs * s + c * s * s for s in cands) >= 0.0:
            continue
        roots = positive_roots(a, bs, c)
        first = next((r for r in roots if r <= end), None)
        s = 0.0 if a < 0.0 else (first if first is not None else end)
        found.append(sign * s)
    return min(found, key=abs) if found else None


def max_tangent(a: float, b: float, c: float, lo: float, hi: float) -> float:
    """Largest slope a + 2 b z + 3 c z^2 of a spring polynomial on [lo, hi] (0 included)."""
    lo, hi = min(lo, 0.0), max(hi, 0.0)
    cands = [lo, 0.0, hi]
    if c < 0.0 and lo < -b / (3.0 * c) < hi:
        cands.append(-b / (3.0 * c))
    return max(a + 2.0 * b * z + 3.0 * c * z * z for z in cands)


def positive_roots(a: float, b: float, c: float) -> list[float]:
    """Real roots s >= 0 of a + b s + c s^2, ascending."""
    if c == 0.0:
        return [-a / b] if b != 0.0 and -a / b >= 0.0 else []
    disc = b * b - 4.0 * a * c
    if disc < 0.0:
        return []
    r = sorted(((-b - math.sqrt(disc)) / (2 * c), (-b + math.sqrt(disc)) / (2 * c)))
    return [x for x in r if x >= 0.0]


def poly(a: float, b: float, c: float, z):
    """``a z + b z^2 + c z^3`` at ``z`` (an array; just ``a z`` when b = c = 0)."""
    z = np.asarray(z, dtype=float)
    if b == 0.0 and c == 0.0:
        return a * z
    return a * z + b * z * z + c * z ** 3
