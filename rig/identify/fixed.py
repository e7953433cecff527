"""The muscle's parameters, and the one check of what ``fix`` may hold.

Every identification method (``freq``, ``time``, ``sysid``) fits the five
parameters of :data:`NAMES` and holds those given in ``fix``. A held value
given as a number is SI; one given as a string is parsed exactly as
``rig identify --fix NAME=VALUE`` parses it (:func:`rig.model.units.parse_quantity`:
a bare number in the paper's units, or a number with a unit suffix).
"""

from __future__ import annotations

import math
from collections.abc import Mapping

from rig.errors import ParameterError
from rig.model import units

__all__ = ["KINDS", "NAMES", "check_fix"]

#: The muscle parameters, in order.
NAMES = ("ki", "kp", "B", "C", "beta")
#: Each parameter's kind of quantity (rig.model.units.QUANTITIES).
KINDS = {"ki": "stiffness", "kp": "stiffness", "B": "viscosity", "C": "force", "beta": "rate"}


def check_fix(fix) -> dict:
    """The held parameters in SI, or ParameterError naming the entry that is wrong.

    Parameters
    ----------
    fix : dict, str or None
        name (ki, kp, B, C or beta) -> value: a number in SI (N/m, N*s/m, N,
        1/s), or a string as on the command line (``"13.05"``, ``"500g/mm"``,
        ``"4903N/m"``). ``kp`` may be 0; every other value is > 0, and all are
        finite. At least one parameter must be left to fit. A string is
        ``--fix``'s ``"NAME=VALUE"``, several separated by commas
        (``"beta=13.05, ki=380"``: values as strings, so in the paper's units).

    Returns
    -------
    dict
        name -> float, SI.

    Raises
    ------
    ParameterError
        An unknown name, a value that is not a number, out of range, or all
        five parameters held.

    Examples
    --------
    >>> out = check_fix({"beta": 13.05, "ki": "380"})   # a string: g/mm, as --fix ki=380
    >>> out["beta"], round(out["ki"], 6)                # N/m: 380 * 9.80665
    (13.05, 3726.527)
    >>> check_fix("beta=13.05") == check_fix({"beta": "13.05"})
    True
    >>> check_fix({"alpha": 3.0})
    Traceback (most recent call last):
    ...
    rig.errors.ParameterError: fix: 'alpha' is not a muscle parameter; allowed: ki, kp, B, C, beta
    """
    fixed = {}
    for name, value in _entries(fix).items():
        if name not in NAMES:
            raise ParameterError(f"fix: {name!r} is not a muscle parameter; allowed: "
                                 f"{', '.join(NAMES)}")
        kind = KINDS[name]
        si_unit = units.QUANTITIES[kind][1]
        if isinstance(value, str):
            v = units.parse_quantity(value, kind, name=f"fix {name}")
        elif isinstance(value, bool):
            raise ParameterError(f"fix {name} = {value!r} is not a number")
        else:
            try:
                v = float(value)
            except (TypeError, ValueError):
                raise ParameterError(f"fix {name} = {value!r} is not a number") from None
        low_ok = v >= 0.0 if name == "kp" else v > 0.0
        if not (math.isfinite(v) and low_ok):
            op = ">=" if name == "kp" else ">"
            given = f"{value!r} ({v:g} {si_unit})" if isinstance(value, str) else \
                f"{v:g} {si_unit}"
            raise ParameterError(f"fix {name} = {given} is out of range; allowed: {op} 0 and "
                                 f"finite {si_unit}")
        fixed[name] = v
    if len(fixed) == len(NAMES):
        raise ParameterError("fix holds all five parameters; nothing is left to fit")
    return fixed


def _entries(fix) -> dict:
    """``fix`` as name -> value: a mapping as it is, ``--fix``'s "NAME=VALUE, ..." parsed."""
    if fix is None:
        return {}
    if isinstance(fix, str):
        out = {}
        for item in (part.strip() for part in fix.split(",")):
            name, sep, value = item.partition("=")
            name = name.strip()
            if not sep or not value.strip():
                raise ParameterError(f"fix = {fix!r}: {item!r} is not NAME=VALUE; allowed: a "
                                     "dict such as {'beta': 13.05} (SI) or a string such as "
                                     "'beta=13.05, ki=380' (paper units)", arguments=("fix",))
            if name in out:
                raise ParameterError(f"fix = {fix!r}: {name} is held twice", arguments=("fix",))
            out[name] = value.strip()
        return out
    if not isinstance(fix, Mapping):
        raise ParameterError(f"fix = {fix!r} is of type {type(fix).__name__}; allowed: a dict "
                             "such as {'beta': 13.05} (SI) or a string such as 'beta=13.05' "
                             "(paper units)", arguments=("fix",))
    return dict(fix)
