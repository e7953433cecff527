"""Muscle and load parameters, SI inside, the paper's units at the edges.

The five muscle parameters and three load parameters of Bawa, Mannard & Stein
(1976), Fig. 1 and Eqs. (1)-(2):

========  ==========================================  ==========  ========
symbol    element                                     paper unit  SI
========  ==========================================  ==========  ========
ki        series (internal) elastic element           g/mm        N/m
kp        parallel elastic element                    g/mm        N/m
B         viscosity, dashpot across kp                g*s/mm      N*s/m
C         force added to the active state per impulse g           N
beta      decay rate of the active state              1/s         1/s
ke        external spring (transducer in series)      g/mm        N/m
M         load mass moved through the pulley          g (mass)    kg
D         external damping                            g*s/mm      N*s/m
========  ==========================================  ==========  ========

Presets
-------
``plantaris`` is the muscle of the paper's Figs. 2-3: B = 4.1 g*s/mm,
kp = 90 g/mm, ki = 220 g/mm, C = 300 g. The paper prints no beta for it. It
says isometric plantaris behaves as a second-order system with a natural
frequency of about 5 Hz (Mannard & Stein 1973). Under isometric conditions
the two rate constants are alpha_iso = (kp + ki)/B (Eq. 11) and beta, and the
natural frequency of the product (s + alpha)(s + beta) is sqrt(alpha*beta),
so

    beta = (2*pi*5 Hz)**2 / alpha_iso = 986.96 / 75.61 = 13.05 1/s.

``table1`` is the paper's Table 1 means (ki 380, kp 103 g/mm, B 6.4 g*s/mm,
C 999 g) with beta derived the same way (alpha_iso = 75.47 1/s,
beta = 13.08 1/s).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace

import numpy as np

from rig.model import units
from rig.errors import ParameterError, check_range

#: Isometric natural frequency of plantaris quoted by the paper, Hz.
PLANTARIS_ISOMETRIC_NATURAL_FREQUENCY_HZ = 5.0
#: The forms of :meth:`Load.to_dict` and :meth:`Load.from_dict`.
LOAD_FORMS = ("si", "paper", "paper_named")
#: Their keys for ke, M, D (``paper_named`` adds ``isometric``).
_FORM_KEYS = {"si": ("ke", "M", "D"), "paper": ("ke", "M", "D"),
              "paper_named": ("ke_g_per_mm", "M_g", "D_g_s_per_mm")}


def paper_to_si(name: str, value, kind: str) -> float:
    """One value of ``from_paper_units`` in SI: a number in the paper's unit, or a string.

    A string is read as the command line reads it (rig.model.units.parse_quantity:
    a bare number in the paper's unit, the paper's unit written out, or an SI
    suffix); anything else is refused naming the argument.
    """
    if isinstance(value, str):
        return units.parse_quantity(value, kind, name=name)
    if isinstance(value, bool) or not isinstance(value, (int, float)) and not hasattr(
            value, "__float__"):
        paper = units.QUANTITIES[kind][0]
        raise ParameterError(f"{name}={value!r} is not a number; allowed: a number in {paper}, "
                             f"or a string with its unit ('66g/mm', '647N/m')",
                             arguments=(name,))
    return float(value) * units.QUANTITIES[kind][2]


def _no_words(cls: str, obj, names) -> None:
    """Refuse a string or bool where the SI constructor takes a number.

    ``Load(ke="66")`` would otherwise read as 66 N/m, while ``"66"`` on the
    command line means 66 g/mm; strings with units go through
    ``from_paper_units``.
    """
    for name in names:
        v = getattr(obj, name)
        if isinstance(v, (str, bytes, bool, np.bool_)):
            raise ParameterError(
                f"{name} = {v!r}: {cls}() takes numbers in SI; allowed: a float, or a string "
                f"with its unit through {cls}.from_paper_units({name}=...)", arguments=(name,))


@dataclass(frozen=True)
class Muscle:
    """The muscle of Fig. 1, in SI units.

    Parameters
    ----------
    ki : float
        Series elastic stiffness, N/m (> 0).
    kp : float
        Parallel elastic stiffness, N/m (>= 0).
    B : float
        Viscosity of the dashpot across kp, N*s/m (> 0).
    C : float
        Active-state force added by each stimulus, N (> 0).
    beta : float
        Decay rate of the active state, 1/s (> 0).

    Examples
    --------
    >>> m = Muscle.from_paper_units(ki=220, kp=90, B=4.1, C=300, beta=13.05)
    >>> round(m.ki, 1)
    2157.5
    """

    ki: float
    kp: float
    B: float
    C: float
    beta: float

    def __post_init__(self) -> None:
        _no_words("Muscle", self, ("ki", "kp", "B", "C", "beta"))
        for name, unit, low, inclusive in (("ki", "N/m", 0.0, False), ("kp", "N/m", 0.0, True),
                                           ("B", "N*s/m", 0.0, False), ("C", "N", 0.0, False),
                                           ("beta", "1/s", 0.0, False)):
            object.__setattr__(self, name, check_range(name, getattr(self, name), unit,
                                                       low=low, low_inclusive=inclusive))

    @classmethod
    def from_paper_units(cls, *, ki: float | str, kp: float | str, B: float | str,
                         C: float | str, beta: float | str) -> "Muscle":
        """Build from g/mm, g*s/mm, g (weight) and 1/s.

        A value may also be a string as the command line takes it: a number
        in the paper's unit, with that unit written out (``"220g/mm"``) or
        with an SI suffix (``"2157N/m"``).
        """
        return cls(ki=paper_to_si("ki", ki, "stiffness"), kp=paper_to_si("kp", kp, "stiffness"),
                   B=paper_to_si("B", B, "viscosity"), C=paper_to_si("C", C, "force"),
                   beta=paper_to_si("beta", beta, "rate"))

    def to_paper_units(self) -> dict:
        """Return ``{"ki", "kp", "B", "C", "beta"}`` in g/mm, g*s/mm, g, 1/s."""
        return {"ki": units.stiffness_from_si(self.ki), "kp": units.stiffness_from_si(self.kp),
                "B": units.viscosity_from_si(self.B), "C": units.force_from_si(self.C),
                "beta": self.beta}

    def to_si(self) -> dict:
        """Return the parameters as a dict in SI."""
        return {"ki": self.ki, "kp": self.kp, "B": self.B, "C": self.C, "beta": self.beta}

    def replace(self, **changes: float) -> "Muscle":
        """Return a copy with some SI values changed (validated again)."""
        return replace(self, **changes)


@dataclass(frozen=True)
class Load:
    """The external load of Fig. 1, in SI units.

    Parameters
    ----------
    ke : float
        External spring stiffness, N/m (>= 0; ``math.inf`` is the isometric
        condition, a clamped load).
    M : float
        Load mass, kg (>= 0; 0 is a pure elastic load).
    D : float
        External damping, N*s/m (>= 0).

    Examples
    --------
    >>> Load.from_paper_units(ke=66, M=300).M
    0.3
    >>> Load.isometric().is_isometric
    True
    """

    ke: float
    M: float = 0.0
    D: float = 0.0

    def __post_init__(self) -> None:
        _no_words("Load", self, ("ke", "M", "D"))
        object.__setattr__(self, "ke", check_range("ke", self.ke, "N/m", low=0.0,
                                                   low_inclusive=True, allow_inf=True))
        object.__setattr__(self, "M", check_range("M", self.M, "kg", low=0.0, low_inclusive=True))
        object.__setattr__(self, "D", check_range("D", self.D, "N*s/m", low=0.0,
                                                  low_inclusive=True))
        if self.is_isometric and (self.M > 0 or self.D > 0):
            raise ParameterError(
                f"M = {self.M:g} kg and D = {self.D:g} N*s/m must be 0 when ke = inf N/m "
                "(isometric: the load is clamped and cannot move)")

    @classmethod
    def isometric(cls) -> "Load":
        """The isometric condition, ke -> infinity (Eqs. 11, 14)."""
        return cls(ke=math.inf)

    @classmethod
    def from_paper_units(cls, *, ke: float | str, M: float | str = 0.0,
                         D: float | str = 0.0) -> "Load":
        """Build from g/mm, grams of mass and g*s/mm.

        A value may also be a string as the command line takes it
        (``ke="66g/mm"``, ``"647N/m"``, ``"inf"``; ``M="0.3kg"``).

        Examples
        --------
        >>> Load.from_paper_units(ke="66g/mm", M="0.3kg") == Load.from_paper_units(ke=66, M=300)
        True
        """
        return cls(ke=paper_to_si("ke", ke, "stiffness"), M=paper_to_si("M", M, "mass"),
                   D=paper_to_si("D", D, "viscosity"))

    def to_paper_units(self) -> dict:
        """Return ``{"ke", "M", "D"}`` in g/mm, g (mass), g*s/mm."""
        return {"ke": units.stiffness_from_si(self.ke), "M": units.mass_from_si(self.M),
                "D": units.viscosity_from_si(self.D)}

    def to_si(self) -> dict:
        """Return the parameters as a dict in SI."""
        return {"ke": self.ke, "M": self.M, "D": self.D}

    def to_dict(self, form: str = "si") -> dict:
        """The load as a JSON-ready dict: the one codec every output uses.

        JSON has no infinity, so the isometric ``ke`` is written as ``None``
        (``null``).

        Parameters
        ----------
        form : {"si", "paper", "paper_named"}
            ``"si"``: ``{"ke", "M", "D"}`` in N/m, kg, N*s/m (a recording's
            ``load_si``, the ``load_si`` of twitch, response and regress JSON);
            ``"paper"``: the same keys in g/mm, g (mass), g*s/mm
            (``load_paper_units``); ``"paper_named"``: ``{"isometric",
            "ke_g_per_mm", "M_g", "D_g_s_per_mm"}``, the units in the keys
            (identify's ``per_recording`` entries).

        Returns
        -------
        dict
            Read back by :meth:`from_dict` with the same ``form``: exactly
            from ``"si"``; from the paper's forms to within the round-off of
            one unit conversion each way.

        Raises
        ------
        ParameterError
            For another ``form``.

        Examples
        --------
        >>> Load.isometric().to_dict()
        {'ke': None, 'M': 0.0, 'D': 0.0}
        >>> Load.from_paper_units(ke=66, M=300).to_dict("paper_named")["M_g"]
        300.0
        """
        iso = self.is_isometric
        if form == "si":
            d = self.to_si()
        elif form in ("paper", "paper_named"):
            d = self.to_paper_units()
        else:
            raise ParameterError(f"form = {form!r} is not a load form; allowed: "
                                 f"{', '.join(LOAD_FORMS)}")
        if iso:
            d["ke"] = None
        if form == "paper_named":
            return {"isometric": iso, "ke_g_per_mm": d["ke"], "M_g": d["M"],
                    "D_g_s_per_mm": d["D"]}
        return d

    @classmethod
    def from_dict(cls, d, form: str = "si") -> "Load":
        """The load of a dict written by :meth:`to_dict` (``ke`` None: isometric).

        Missing ``M`` and ``D`` are 0, as in the constructor.

        Parameters
        ----------
        d : mapping
            The dict, in ``form``.
        form : {"si", "paper", "paper_named"}
            As in :meth:`to_dict`.

        Returns
        -------
        Load

        Raises
        ------
        TypeError
            When ``d`` is not a mapping, lacks ``ke`` or has another key (as
            ``Load(**d)`` would).
        ParameterError
            For a value out of range (the constructor's checks), a
            ``paper_named`` dict whose ``isometric`` flag disagrees with its
            ``ke``, or another ``form``.

        Examples
        --------
        >>> Load.from_dict({"ke": None, "M": 0.0, "D": 0.0}).is_isometric
        True
        >>> ld = Load.from_paper_units(ke=20, M=100, D=0.5)
        >>> Load.from_dict(ld.to_dict()) == ld
        True
        """
        if form not in LOAD_FORMS:
            raise ParameterError(f"form = {form!r} is not a load form; allowed: "
                                 f"{', '.join(LOAD_FORMS)}")
        if not isinstance(d, Mapping):
            raise TypeError(f"a load ({form}) must be a mapping; got {type(d).__name__}")
        keys = _FORM_KEYS[form]
        extra = sorted(set(d) - set(keys) - ({"isometric"} if form == "paper_named" else set()))
        if extra or keys[0] not in d:
            raise TypeError(f"a load ({form}) has the keys {sorted(d)}; expected "
                            f"{', '.join(keys)} ({keys[0]} required)")
        ke, M, D = (d.get(k, 0.0) for k in keys)
        ke = math.inf if ke is None else ke
        if form == "paper_named" and "isometric" in d and bool(d["isometric"]) != math.isinf(ke):
            raise ParameterError(f"isometric = {d['isometric']!r} disagrees with ke_g_per_mm = "
                                 f"{d['ke_g_per_mm']!r} g/mm (null or inf when isometric)")
        if form == "si":
            return cls(ke=ke, M=M, D=D)
        return cls.from_paper_units(ke=ke, M=M, D=D)

    @property
    def is_isometric(self) -> bool:
        """True for ke = inf (the load is clamped)."""
        return math.isinf(self.ke)

    @property
    def is_elastic(self) -> bool:
        """True for a pure elastic load (M = D = 0, finite ke), Eq. (8)."""
        return not self.is_isometric and self.M == 0.0 and self.D == 0.0


def beta_from_isometric_natural_frequency(ki: float, kp: float, B: float,
                                          f_n_hz: float) -> float:
    """Active-state rate beta from an isometric natural frequency.

    Parameters
    ----------
    ki, kp : float
        Stiffnesses (any consistent unit, e.g. g/mm).
    B : float
        Viscosity in the same force unit per (length/s) (e.g. g*s/mm).
    f_n_hz : float
        Natural frequency of the isometric second-order response, Hz.

    Returns
    -------
    float
        beta in 1/s: (2*pi*f_n)**2 / alpha_iso with alpha_iso = (kp + ki)/B
        (Eq. 11).
    """
    alpha_iso = (kp + ki) / B
    return (2.0 * math.pi * f_n_hz) ** 2 / alpha_iso


def _preset(ki: float, kp: float, B: float, C: float) -> Muscle:
    beta = beta_from_isometric_natural_frequency(ki, kp, B, PLANTARIS_ISOMETRIC_NATURAL_FREQUENCY_HZ)
    return Muscle.from_paper_units(ki=ki, kp=kp, B=B, C=C, beta=beta)


#: Named muscles; values in the paper's units (see the module docstring).
PRESETS = {
    "plantaris": _preset(ki=220.0, kp=90.0, B=4.1, C=300.0),
    "table1": _preset(ki=380.0, kp=103.0, B=6.4, C=999.0),
}


def preset(name: str) -> Muscle:
    """Return a named muscle (``plantaris`` or ``table1``).

    Parameters
    ----------
    name : str
        ``"plantaris"`` (the paper's Figs. 2-3 muscle) or ``"table1"`` (the
        means of its Table 1); beta from a 5 Hz isometric natural frequency.

    Returns
    -------
    Muscle
        SI units.

    Raises
    ------
    ParameterError
        For an unknown name.

    Examples
    --------
    >>> p = preset("plantaris").to_paper_units()
    >>> p["ki"], p["kp"], p["B"], p["C"]
    (220.0, 90.0, 4.1, 300.0)
    """
    try:
        return PRESETS[name]
    except KeyError:
        raise ParameterError(
            f"muscle = {name!r} is not a preset; allowed: {', '.join(sorted(PRESETS))}") from None
