"""Unit conversion between SI and the paper's units, in one place.

The rig computes in SI (N, m, s, kg). The paper (Bawa, Mannard & Stein 1976)
uses grams weight, millimetres and seconds, with masses in grams of mass.

* 1 g (weight) = 9.80665e-3 N (standard gravity; the paper's Table 1 used 9.8).
* 1 g/mm       = 9.80665 N/m
* 1 g*s/mm     = 9.80665 N*s/m
* 1 g (mass)   = 1e-3 kg

Examples
--------
>>> round(stiffness_to_si(66.0), 3)
647.239
>>> round(force_from_si(2.942), 1)
300.0
"""

from __future__ import annotations

import math
import re
import sys

from rig.errors import ParameterError

#: Standard gravity, m/s**2: converts grams weight to newtons.
G_STANDARD = 9.80665
#: One gram weight in newtons.
GRAM_FORCE_N = G_STANDARD * 1e-3
#: One g/mm in N/m.
G_PER_MM_N_PER_M = G_STANDARD
#: One g*s/mm in N*s/m.
G_S_PER_MM_N_S_PER_M = G_STANDARD
#: One gram of mass in kg.
GRAM_MASS_KG = 1e-3


def stiffness_to_si(k_g_per_mm: float) -> float:
    """g/mm -> N/m (inf stays inf)."""
    return k_g_per_mm * G_PER_MM_N_PER_M


def stiffness_from_si(k_n_per_m: float) -> float:
    """N/m -> g/mm."""
    return k_n_per_m / G_PER_MM_N_PER_M


def viscosity_to_si(b_g_s_per_mm: float) -> float:
    """g*s/mm -> N*s/m."""
    return b_g_s_per_mm * G_S_PER_MM_N_S_PER_M


def viscosity_from_si(b_n_s_per_m: float) -> float:
    """N*s/m -> g*s/mm."""
    return b_n_s_per_m / G_S_PER_MM_N_S_PER_M


def force_to_si(f_g: float) -> float:
    """grams weight -> N."""
    return f_g * GRAM_FORCE_N


def force_from_si(f_n: float) -> float:
    """N -> grams weight."""
    return f_n / GRAM_FORCE_N


def mass_to_si(m_g: float) -> float:
    """grams of mass -> kg."""
    return m_g * GRAM_MASS_KG


def mass_from_si(m_kg: float) -> float:
    """kg -> grams of mass."""
    return m_kg / GRAM_MASS_KG


def length_to_si(x_mm: float) -> float:
    """mm -> m."""
    return x_mm * 1e-3


def length_from_si(x_m: float) -> float:
    """m -> mm."""
    return x_m * 1e3


#: Quantity kinds: (paper unit, SI unit, paper->SI factor, accepted SI suffixes,
#: accepted paper-unit suffixes). Suffixes are compared lower case, without spaces.
QUANTITIES = {
    "stiffness": ("g/mm", "N/m", G_PER_MM_N_PER_M, ("n/m",), ("g/mm",)),
    "viscosity": ("g*s/mm", "N*s/m", G_S_PER_MM_N_S_PER_M, ("ns/m", "n*s/m", "n.s/m", "n\u00b7s/m"),
                  ("g*s/mm", "gs/mm", "g.s/mm", "g\u00b7s/mm")),
    "force": ("g", "N", GRAM_FORCE_N, ("n",), ("g",)),
    "mass": ("g", "kg", GRAM_MASS_KG, ("kg",), ("g",)),
    "rate": ("1/s", "1/s", 1.0, ("1/s", "/s", "hz"), ()),
    "time": ("s", "s", 1.0, ("s",), ()),
    # Coefficients of the nonlinear variants (rig.model.nonlinearity): g/mm^n = 9.80665e-3 N
    # per (1e-3 m)^n, g*s^n/mm^n likewise; mm/s = 1e-3 m/s; a count of impulses.
    "stiffness2": ("g/mm^2", "N/m^2", GRAM_FORCE_N / 1e-6, ("n/m^2", "n/m2", "n/m\u00b2"),
                   ("g/mm^2", "g/mm2", "g/mm\u00b2")),
    "stiffness3": ("g/mm^3", "N/m^3", GRAM_FORCE_N / 1e-9, ("n/m^3", "n/m3", "n/m\u00b3"),
                   ("g/mm^3", "g/mm3", "g/mm\u00b3")),
    "viscosity2": ("g*s^2/mm^2", "N*s^2/m^2", GRAM_FORCE_N / 1e-6,
                   ("n*s^2/m^2", "ns^2/m^2", "ns2/m2", "n\u00b7s\u00b2/m\u00b2"),
                   ("g*s^2/mm^2", "gs^2/mm^2", "gs2/mm2", "g\u00b7s\u00b2/mm\u00b2")),
    "viscosity3": ("g*s^3/mm^3", "N*s^3/m^3", GRAM_FORCE_N / 1e-9,
                   ("n*s^3/m^3", "ns^3/m^3", "ns3/m3", "n\u00b7s\u00b3/m\u00b3"),
                   ("g*s^3/mm^3", "gs^3/mm^3", "gs3/mm3", "g\u00b7s\u00b3/mm\u00b3")),
    "velocity": ("mm/s", "m/s", 1e-3, ("m/s",), ("mm/s",)),
    "count": ("impulses", "impulses", 1.0, ("impulses", "impulse"), ()),
}

_NUM = re.compile(r"^\s*([+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?|[+-]?inf(?:inity)?|[+-]?nan)"
                  r"\s*(.*?)\s*$", re.IGNORECASE)


def units_hint(kind: str) -> str:
    """How a value of ``kind`` may be written, for messages (``'66' or '66g/mm' (g/mm), ...``)."""
    paper_unit, si_unit, _, si, paper = QUANTITIES[kind]
    if paper_unit == si_unit:
        return f"a number in {si_unit}"
    return f"a bare number or a '{paper[0]}' suffix in {paper_unit}, or an SI suffix '{si_unit}'"


def parse_quantity(text: str, kind: str, *, name: str) -> float:
    """Parse a command-line value into SI.

    A bare number, or a number with the paper's unit (``66g/mm``, ``4.1g*s/mm``,
    ``300g``), is in the paper's unit for ``kind``; a number followed by an SI
    suffix (``647N/m``, ``40Ns/m``, ``2.94N``, ``0.3kg``) is taken as SI.
    ``inf`` (typed as such) is returned as ``math.inf``; range checks happen
    later. A number too large for a float (``1e400``) and ``nan`` are refused
    here: they are never isometric.

    Parameters
    ----------
    text : str
        The value as typed.
    kind : str
        One of ``QUANTITIES``.
    name : str
        Option name for the error message (``"--ke"``).

    Returns
    -------
    float
        The value in SI units.

    Raises
    ------
    ParameterError
        If the text is not a number, overflows, or carries a suffix that does not fit.

    Examples
    --------
    >>> parse_quantity("66", "stiffness", name="--ke")
    647.2389
    >>> parse_quantity("647N/m", "stiffness", name="--ke")
    647.0
    >>> parse_quantity("300g", "mass", name="--M")
    0.3
    """
    paper_unit, si_unit, factor, suffixes, paper_suffixes = QUANTITIES[kind]
    m = _NUM.match(str(text))
    if not m or not str(text).strip():
        raise ParameterError(
            f"{name} = {str(text)!r} is not a number; give {units_hint(kind)}")
    number = m.group(1)
    value = float(number)
    if value != value:
        raise ParameterError(f"{name} = {str(text)!r} is not a number (nan); give "
                             f"{units_hint(kind)}")
    if math.isinf(value) and "inf" not in number.lower():
        raise ParameterError(
            f"{name} = {str(text)!r} is too large for a float (max {sys.float_info.max:.3g}); "
            f"give a finite value in {paper_unit}" + (" or 'inf'" if kind == "stiffness" else ""))
    suffix = m.group(2).replace(" ", "").lower()
    if suffix == "" or suffix in paper_suffixes:
        return value * factor
    if suffix in suffixes or suffix == si_unit.lower():
        return value
    raise ParameterError(
        f"{name} = {str(text)!r}: unknown unit {m.group(2)!r}; give {units_hint(kind)}")
