"""Nonlinear variants of the rig's muscle and load, built from MuJoCo's own elements.

The paper's muscle is linear (Eqs. 1-2). Each variant here bends one element,
off by default; off, the model is today's linear one bit for bit. The laws
are MuJoCo's (checked on MuJoCo 4.0.1; docs/nonlinear-variants.md), written
with e = the element's extension (lengthening positive, the paper's sign
convention) and v = its lengthening velocity:

=============  ======================================  =====================================
field (SI)     MuJoCo element                          force (tension positive)
=============  ======================================  =====================================
ki2, ki3       ``ki_series`` stiffness "ki ki2 ki3"    Fs = ki e + ki2 e^2 + ki3 e^3, e = x2
kp2, kp3       ``kp_parallel`` stiffness               Fp = kp e + kp2 e^2 + kp3 e^3, e = x1
B2, B3         ``B_dashpot`` damping "B B2 B3"         Fd = B v + B2 v|v| + B3 v^3, v = x1'
fv_vmax        affine gain "C 0 -C/vmax", forcerange   Fa = C a max(0, 1 - u/vmax), u = -x1'
act_max        ``actlimited``, actrange "0 N"          a <- min(a + 1, N) at each stimulus
friction       ``frictionloss`` on the load slider     Coulomb friction of that size (soft)
=============  ======================================  =====================================

Polynomial terms are plain powers: e^2 is not |e| e. In a contraction the
parallel spring is shortened (x1 < 0), so kp2 > 0 *softens* it there;
parallel stiffening is kp2 < 0 or kp3 > 0. MuJoCo asks (and does not
enforce) that a polynomial keep its sign, z f(z) >= 0; :func:`rig.model.polynomial.sign_loss`
finds where it does not, within the range a run reaches.

Units: SI inside (N/m^2, N/m^3, N*s^2/m^2, N*s^3/m^3, m/s, impulses, N); the
paper's g/mm^2, g/mm^3, g*s^2/mm^2, g*s^3/mm^3, mm/s, impulses and g weight
at the edges (:meth:`Nonlinearity.from_paper_units`, rig.model.units).

Examples
--------
>>> nl = Nonlinearity.from_paper_units(kp3=50.0)
>>> nl.active, round(nl.kp3 / 1e6, 4)    # 50 g/mm^3 = 50 * 9.80665e6 N/m^3
(('kp3',), 490.3325)
>>> Nonlinearity().is_linear
True
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

import numpy as np

from rig.errors import DivergenceError, ParameterError
from rig.model import units
from rig.model.polynomial import poly, sign_loss

#: Field -> (command-line option, quantity kind of rig.model.units, off value, text).
VARIANTS = {
    "ki2": ("--ki2", "stiffness2", 0.0, "quadratic term of the series spring ki"),
    "ki3": ("--ki3", "stiffness3", 0.0, "cubic term of the series spring ki"),
    "kp2": ("--kp2", "stiffness2", 0.0, "quadratic term of the parallel spring kp"),
    "kp3": ("--kp3", "stiffness3", 0.0, "cubic term of the parallel spring kp"),
    "B2": ("--B2", "viscosity2", 0.0, "v|v| term of the dashpot B"),
    "B3": ("--B3", "viscosity3", 0.0, "cubic term of the dashpot B"),
    "fv_vmax": ("--fv-vmax", "velocity", math.inf,
                "force-velocity: active force C*a*(1 - u/vmax), u the shortening speed"),
    "act_max": ("--act-max", "count", math.inf, "saturation of the active state at N*C"),
    "friction": ("--friction", "force", 0.0, "Coulomb friction of the load's pulley"),
}
#: The variants made of MuJoCo's tendon polynomials (MuJoCo >= 3.7.0; MJX ignores them).
POLYNOMIAL = ("ki2", "ki3", "kp2", "kp3", "B2", "B3")
#: The variants checked against the independent solution (rig.theory.reference).
SMOOTH = POLYNOMIAL + ("fv_vmax", "act_max")
#: First MuJoCo with polynomial tendon stiffness and damping.
POLYNOMIAL_MUJOCO = (3, 7, 0)
#: A velocity beyond vmax by more than this fraction is reported (round-off margin).
VMAX_TOLERANCE = 1e-9
_SI_UNIT = {k: units.QUANTITIES[kind][1] for k, (_, kind, _, _) in VARIANTS.items()}


@dataclass(frozen=True)
class Nonlinearity:
    """The nonlinear variants of one run, SI; every field off by default.

    Parameters
    ----------
    ki2, ki3 : float
        Quadratic (N/m^2) and cubic (N/m^3) terms of the series spring; any
        finite sign.
    kp2, kp3 : float
        The same for the parallel spring (N/m^2, N/m^3).
    B2, B3 : float
        v|v| (N*s^2/m^2) and v^3 (N*s^3/m^3) terms of the dashpot.
    fv_vmax : float
        Shortening speed at which the active force falls to 0, m/s (> 0;
        ``inf`` = off).
    act_max : float
        Most active state, impulses (> 0; ``inf`` = off): the active force
        saturates at act_max * C.
    friction : float
        Coulomb friction on the load, N (>= 0; 0 = off); needs a load mass.
    """

    ki2: float = 0.0
    ki3: float = 0.0
    kp2: float = 0.0
    kp3: float = 0.0
    B2: float = 0.0
    B3: float = 0.0
    fv_vmax: float = math.inf
    act_max: float = math.inf
    friction: float = 0.0

    def __post_init__(self) -> None:
        for f in fields(self):
            name, value = f.name, getattr(self, f.name)
            unit = _SI_UNIT[name]
            try:
                v = float(value)
            except (TypeError, ValueError):
                raise ParameterError(f"{name} = {value!r} is not a number ({unit})") from None
            if name in POLYNOMIAL:
                ok, rng = math.isfinite(v), "finite, any sign (0 = off)"
            elif name == "friction":
                ok, rng = math.isfinite(v) and v >= 0.0, ">= 0 and finite (0 = off)"
            else:
                ok, rng = v > 0.0, "> 0, or inf (off)"
            if not ok:
                raise ParameterError(f"{name} = {v:g} {unit} is out of range; allowed: {rng}")
            object.__setattr__(self, name, v)

    # ------------------------------------------------------------------ construction

    @classmethod
    def from_paper_units(cls, **values: float) -> Nonlinearity:
        """Build from the paper's units (g/mm^2, g/mm^3, g*s^2/mm^2, g*s^3/mm^3, mm/s, g)."""
        si = {}
        for name, value in values.items():
            if name not in VARIANTS:
                raise ParameterError(f"{name!r} is not a variant; allowed: {', '.join(VARIANTS)}")
            si[name] = float(value) * units.QUANTITIES[VARIANTS[name][1]][2]
        return cls(**si)

    @classmethod
    def parse(cls, texts: dict) -> Nonlinearity:
        """Build from option texts (``{"kp3": "50"}``; bare numbers in the paper's units).

        Values go through :func:`rig.model.units.parse_quantity`, so ``50g/mm^3``
        and ``4.9e8N/m^3`` are accepted too; messages name the option.
        """
        si = {}
        for name, text in texts.items():
            if text is None:
                continue
            option, kind, _, _ = VARIANTS[name]
            v = units.parse_quantity(text, kind, name=option)
            try:
                cls(**{name: v})
            except ParameterError:
                paper, si_unit = units.QUANTITIES[kind][:2]
                rng = {"friction": ">= 0", "fv_vmax": "> 0 or inf",
                       "act_max": "> 0 or inf"}.get(name, "finite, any sign")
                raise ParameterError(f"{option} = {str(text)!r} is out of range; allowed: "
                                     f"{rng} {paper}" + (f" (SI: {si_unit})" if paper != si_unit
                                                         else "")) from None
            si[name] = v
        return cls(**si)

    # ------------------------------------------------------------------ what is on

    @property
    def active(self) -> tuple[str, ...]:
        """Names of the variants switched on, in :data:`VARIANTS` order."""
        return tuple(k for k, (_, _, off, _) in VARIANTS.items() if getattr(self, k) != off)

    @property
    def is_linear(self) -> bool:
        """True when every variant is off (today's linear model)."""
        return not self.active

    @property
    def polynomial(self) -> tuple[str, ...]:
        """Active variants that are tendon polynomials (need MuJoCo >= 3.7.0)."""
        return tuple(k for k in self.active if k in POLYNOMIAL)

    def options(self, names=None) -> str:
        """The active variants as typed on the command line (``--kp3, --friction``).

        For the JSON a command writes (``predicted_max_rel_error_reason``);
        messages name the Python arguments (:meth:`names`).
        """
        names = self.active if names is None else names
        return ", ".join(VARIANTS[k][0] for k in names)

    def names(self, names=None) -> str:
        """The active variants as Python arguments (``kp3, friction``), for messages.

        A message lists them in ``arguments`` (rig.errors.ParameterError), so
        the command line shows its flags (``--kp3, --friction``).
        """
        return ", ".join(self.active if names is None else names)

    def strength(self, name: str) -> float:
        """Study strength of one variant: its value, or 1/vmax (s/m) and 1/N (0 = off)."""
        v = getattr(self, name)
        return 1.0 / v if name in ("fv_vmax", "act_max") else v

    # ------------------------------------------------------------------ force laws (SI)

    def series_force(self, ki: float, x2):
        """Tension of the series spring, N: ki x2 + ki2 x2^2 + ki3 x2^3 (x2 in m)."""
        return poly(ki, self.ki2, self.ki3, x2)

    def parallel_force(self, kp: float, x1):
        """Tension of the parallel spring, N: kp x1 + kp2 x1^2 + kp3 x1^3 (x1 in m)."""
        return poly(kp, self.kp2, self.kp3, x1)

    def dashpot_force(self, B: float, v):
        """Force of the dashpot, N: B v + B2 v|v| + B3 v^3 (v = x1', m/s)."""
        v = np.asarray(v, dtype=float)
        return B * v + self.B2 * v * np.abs(v) + self.B3 * v ** 3

    def active_force(self, C: float, a, u=0.0):
        """Active force, N: C a max(0, 1 - u/vmax) (u = -x1', shortening speed, m/s)."""
        a = np.asarray(a, dtype=float)
        if math.isinf(self.fv_vmax):
            return C * a
        return C * a * np.maximum(0.0, 1.0 - np.asarray(u, dtype=float) / self.fv_vmax)

    def saturate(self, a):
        """The active state after the clamp: min(a, act_max), impulses."""
        return np.minimum(a, self.act_max)

    # ------------------------------------------------------------------ checks

    def check_load(self, load) -> None:
        """Refuse a variant the load cannot carry (friction needs a moving mass).

        Raises
        ------
        ParameterError
            ``friction`` with ``ke = inf`` (the load is clamped) or ``M = 0``
            (MuJoCo's soft friction on the massless load node is inert: its
            stick viscosity scales with the node mass, ~1e4 m/dt).
        """
        if self.friction == 0.0:
            return
        value = f"{units.force_from_si(self.friction):g} g"
        if load.is_isometric:
            raise ParameterError(f"friction = {value} is not allowed with ke inf: the "
                                 "isometric load is clamped and cannot slide; allowed: "
                                 "friction 0", arguments=("friction", "ke"))
        if load.M == 0.0:
            raise ParameterError(
                f"friction = {value} needs a load mass: with M = 0 the load is the massless "
                "load node, on which MuJoCo's soft frictionloss is inert (its stick viscosity "
                "scales with the node's mass); allowed: friction 0, or M > 0",
                arguments=("friction", "M"))

    def check_mujoco(self, version: str) -> None:
        """Refuse tendon polynomials on a MuJoCo older than 3.7.0 (naming both versions)."""
        if not self.polynomial:
            return
        have = tuple(int(p) for p in _version_numbers(version))
        if have < POLYNOMIAL_MUJOCO:
            need = ".".join(map(str, POLYNOMIAL_MUJOCO))
            raise ParameterError(
                f"{self.names(self.polynomial)} need MuJoCo >= {need} (polynomial tendon "
                f"stiffness and damping); this is MuJoCo {version}; allowed: upgrade MuJoCo "
                "or leave these variants at 0", arguments=self.polynomial)

    def check_ranges(self, muscle, ranges: dict, *, before_run: bool) -> None:
        """Refuse a run whose elements lose their force's sign, or exceed vmax.

        Parameters
        ----------
        muscle : Muscle
            The linear coefficients ki, kp, B (SI).
        ranges : dict
            ``{"x2": (lo, hi), "x1": (lo, hi), "v1": (lo, hi)}``: extension of
            the series spring and of the parallel spring, m, and the
            lengthening velocity of the contractile node, m/s, that the run
            reaches (before a run: the linear model's, from
            rig.theory.reference.linear_ranges; after it: the recording's).
        before_run : bool
            True: raise ParameterError (exit 2); False: DivergenceError (exit 3).
            The vmax check is made after a run only.
        """
        err = ParameterError if before_run else DivergenceError
        when = ("the linear model of this run reaches" if before_run
                else "the run reached")
        for name, lin, b, c, key, what, sym, unit in (
                ("ki", muscle.ki, self.ki2, self.ki3, "x2", "series spring", "x2", "mm"),
                ("kp", muscle.kp, self.kp2, self.kp3, "x1", "parallel spring", "x1", "mm"),
                ("B", muscle.B, self.B2, self.B3, "v1", "dashpot", "x1'", "mm/s")):
            if (b == 0.0 and c == 0.0) or key not in ranges:
                continue
            lo, hi = ranges[key]
            z = sign_loss(lin, b, c, lo, hi, odd=name == "B")
            if z is not None:
                on = [k for k in (name + "2", name + "3") if getattr(self, k) != 0.0]
                opts = self.names(on)
                raise err(
                    f"{opts}: the {what}'s force loses its sign (z*f(z) < 0) from {sym} = "
                    f"{1e3 * z:.4g} {unit}, and {when} {sym} = {1e3 * lo:.4g} .. {1e3 * hi:.4g} "
                    f"{unit}: a spring would push the wrong way, a dashpot inject energy; allowed: "
                    "coefficients with z*f(z) >= 0 over the range (for f = a z + b z^2 + "
                    "c z^3 everywhere: c >= 0 and b^2 <= 4 a c)", arguments=on)
        # Before a run the speed is not known: the law itself holds the muscle's own
        # shortening below vmax (the linear model's speed says nothing about it).
        if math.isfinite(self.fv_vmax) and "v1" in ranges and not before_run:
            u = -ranges["v1"][0]
            if u > self.fv_vmax * (1.0 + VMAX_TOLERANCE):
                vmax = units.length_from_si(self.fv_vmax)
                raise err(f"fv_vmax = {vmax:g} mm/s: {when} a shortening speed of "
                          f"{units.length_from_si(u):.4g} mm/s, beyond vmax, where the "
                          "force-velocity law C*a*(1 - u/vmax) would push; allowed: "
                          "a larger fv_vmax", arguments=("fv_vmax",))

    def sign_limits(self, muscle, reach: float = 1.0) -> dict:
        """Where each polynomial element first loses its sign within +-reach (m, or m/s).

        Returns ``{"kp2": "x1 = -1.25 mm", ...}`` for the elements that do, for
        messages after a run ran away.
        """
        out = {}
        for name, lin, sym, unit in (("ki", muscle.ki, "x2", "mm"), ("kp", muscle.kp, "x1", "mm"),
                                     ("B", muscle.B, "x1'", "mm/s")):
            b, c = getattr(self, name + "2"), getattr(self, name + "3")
            if b == 0.0 and c == 0.0:
                continue
            z = sign_loss(lin, b, c, -reach, reach, odd=name == "B")
            if z is not None:
                out[self.names([k for k in (name + "2", name + "3") if getattr(self, k)])] = \
                    f"{sym} = {1e3 * z:.4g} {unit}"
        return out

    # ------------------------------------------------------------------ description

    def to_paper_units(self) -> dict:
        """Every field in the paper's units (off: 0, or None for fv_vmax/act_max inf)."""
        return {k: _clean(getattr(self, k) / units.QUANTITIES[VARIANTS[k][1]][2])
                for k in VARIANTS}

    def to_si(self) -> dict:
        """Every field in SI (inf -> None)."""
        return {k: _clean(getattr(self, k)) for k in VARIANTS}

    def to_dict(self) -> dict:
        """JSON-ready: ``active`` (field names), ``si``, ``paper_units`` and the units."""
        return {"active": list(self.active), "si": self.to_si(),
                "paper_units": self.to_paper_units(),
                "units_si": dict(_SI_UNIT),
                "units_paper": {k: units.QUANTITIES[VARIANTS[k][1]][0] for k in VARIANTS}}

    @classmethod
    def from_dict(cls, d: dict | None) -> Nonlinearity:
        """Inverse of :meth:`to_dict` (None -> all off)."""
        if not d:
            return cls()
        si = d.get("si", {})
        return cls(**{k: (VARIANTS[k][2] if si.get(k) is None else si[k])
                      for k in VARIANTS if k in si})

    def for_load(self, load) -> Nonlinearity:
        """This variant set with friction dropped where the load cannot slide (M = 0 or ke inf)."""
        if self.friction and (load.is_isometric or load.M == 0.0):
            return replace(self, friction=0.0)
        return self


#: All variants off: today's linear model.
LINEAR = Nonlinearity()


def variants_or_none(nonlinearity) -> "Nonlinearity | None":
    """``nonlinearity`` checked: the Nonlinearity when it bends an element, else None.

    Raises
    ------
    ParameterError
        Neither None nor a :class:`Nonlinearity` (names ``nonlinearity``).
    """
    if nonlinearity is None:
        return None
    if not isinstance(nonlinearity, Nonlinearity):
        raise ParameterError(f"nonlinearity = {nonlinearity!r} is not a Nonlinearity; allowed: "
                             "rig.model.nonlinearity.Nonlinearity(...) or None",
                             arguments=("nonlinearity",))
    return None if nonlinearity.is_linear else nonlinearity


def _clean(v: float):
    return None if isinstance(v, float) and math.isinf(v) else v


def _version_numbers(version: str) -> list[int]:
    out = []
    for part in str(version).split(".")[:3]:
        digits = "".join(ch for ch in part if ch.isdigit())
        out.append(int(digits) if digits else 0)
    return out + [0] * (3 - len(out))
