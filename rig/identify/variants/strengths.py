"""The variants a comparison can fit: each one's strength, its scale, its bounds and its null.

Each variant of :mod:`rig.model.nonlinearity` that the comparison fits adds
one parameter, its *strength*, fitted as a dimensionless ``z`` so that
``z = 1`` is a nonlinearity as large as the linear element over the range
the linear model reaches (:func:`rig.theory.reference.linear_ranges`, Eqs. 5
and 21 superposed over the train; X1, X2 the largest extensions of the
parallel and series springs, m, V the dashpot's largest speed, m/s, A the
largest active state, impulses):

==========  ==================================  ====================  ==============
CLI name    field (SI) from z                   bounds of z           null (linear)
==========  ==================================  ====================  ==============
ki2, ki3    z ki / X2, z ki / X2^2              (-0.8, 0.8), (-0.8,)  z = 0, interior
kp2, kp3    z kp / X1, z kp / X1^2              (-0.8, 0.8), (-0.8,)  z = 0, interior
B2, B3      z B / V, z B / V^2                  (-0.8,)               z = 0, interior
fv-vmax     vmax = V / z (m/s)                  [0, ...)              z = 0, boundary
act-max     act_max = A (1 - z) (impulses)      [0, 0.98]             z = 0, boundary
==========  ==================================  ====================  ==============

The lower bounds keep each element's force of one sign over the linear
range (``z > -1``; a quadratic spring also ``z < 1``); the upper end of the
rest is :data:`Z_MAX`. Saturation below the largest state A is felt only at the
train's peaks, so act-max is measured down from A: ``z = 0`` is the linear model
(``act_max >= A`` is never reached), ``z -> 1`` clamps every stimulus; the
null set ``act_max >= A`` makes its test irregular (the strength is not
identified under the null; the chi-bar-squared is then approximate, and
its linear cells in docs/data/variant_comparison.json show the false picks).
``friction`` is not fitted: it acts only on a moving
load mass, and identify's loads (springs, the clamp) have none.

Examples
--------
>>> v = VARIANTS["kp3"]
>>> v.field, v.boundary, v.paper_unit
('kp3', False, 'g/mm^3')
>>> VARIANTS["act-max"].boundary
True
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from rig.model import units
from rig.model.nonlinearity import VARIANTS as FIELDS

__all__ = ["NAMES", "Scales", "Variant", "VARIANTS", "Z_MAX"]

#: Largest dimensionless strength a fit may reach (a nonlinearity 100 times the linear
#: element at the linear range; act-max and fv-vmax: a state or speed 1/100 of it).
Z_MAX = 100.0


@dataclass(frozen=True)
class Scales:
    """The linear model's reach under the recordings (SI): the strengths' units.

    Attributes
    ----------
    x1, x2 : float
        Largest |extension| of the parallel and the series spring, m.
    v1 : float
        Largest |lengthening velocity| of the contractile node, m/s.
    a : float
        Largest active state, impulses.
    """

    x1: float
    x2: float
    v1: float
    a: float


@dataclass(frozen=True)
class Variant:
    """One fittable variant (module doc's table).

    Attributes
    ----------
    name : str
        Its CLI name (``kp3``, ``fv-vmax``, ``act-max``).
    field : str
        The :class:`rig.model.nonlinearity.Nonlinearity` field.
    linear : str
        The linear parameter it scales against (ki, kp, B), or "" (fv, act).
    power : int
        Extension's power in the unit (1 quadratic, 2 cubic), or 0.
    z_bounds : tuple of float
        Bounds of the dimensionless strength.
    boundary : bool
        True where the linear model sits on the bound (z = 0, vmax or act_max
        infinite): the likelihood-ratio test's null distribution is then the
        chi-bar-squared 1/2 chi2_0 + 1/2 chi2_1 (Self & Liang 1987).
    """

    name: str
    field: str
    linear: str
    power: int
    z_bounds: tuple
    boundary: bool

    @property
    def paper_unit(self) -> str:
        """The field's unit in the paper's units (``g/mm^3``, ``mm/s``, ``impulses``)."""
        return units.QUANTITIES[FIELDS[self.field][1]][0]

    def unit_si(self, muscle, scales: Scales) -> float:
        """The SI coefficient of ``z = 1`` (polynomials), or V (fv-vmax) or A (act-max)."""
        if self.field == "fv_vmax":
            return scales.v1
        if self.field == "act_max":
            return scales.a
        reach = {"ki": scales.x2, "kp": scales.x1, "B": scales.v1}[self.linear]
        return getattr(muscle, self.linear) / reach ** self.power

    def value_si(self, z: float, unit: float) -> float:
        """The field's SI value at strength ``z`` (inf for fv-vmax, act-max at z <= 0)."""
        if self.field == "act_max":
            return unit * (1.0 - z)
        if self.boundary:
            return math.inf if z <= 0.0 else unit / z
        return z * unit

    def to_paper(self, value_si: float) -> float:
        """SI value -> the paper's units."""
        return value_si / units.QUANTITIES[FIELDS[self.field][1]][2]


def _poly(name, linear, power, quadratic):
    lo = -0.8
    return Variant(name, name, linear, power, (lo, 0.8 if quadratic else Z_MAX), False)


#: CLI name -> Variant, in rig.model.nonlinearity's order.
VARIANTS = {
    "ki2": _poly("ki2", "ki", 1, True),
    "ki3": _poly("ki3", "ki", 2, False),
    "kp2": _poly("kp2", "kp", 1, True),
    "kp3": _poly("kp3", "kp", 2, False),
    "B2": _poly("B2", "B", 1, False),
    "B3": _poly("B3", "B", 2, False),
    "fv-vmax": Variant("fv-vmax", "fv_vmax", "", 0, (0.0, Z_MAX), True),
    "act-max": Variant("act-max", "act_max", "", 0, (0.0, 0.98), True),
}
#: The names ``--variants`` takes.
NAMES = tuple(VARIANTS)
