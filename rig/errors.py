"""Exception hierarchy of the rig.

Every error the rig raises on purpose derives from :class:`RigError`, so a
caller (the CLI above all) can tell a user mistake or a numerical failure from
a programming bug.
"""

from __future__ import annotations


class RigError(Exception):
    """Base class of every error raised on purpose by the rig.

    ``arguments``: the Python argument names its message mentions (see
    :class:`ParameterError`), which the command line writes as its flags.
    """

    def __init__(self, message: str = "", *, arguments=()) -> None:
        super().__init__(message)
        self.arguments = tuple(arguments)

    def __reduce__(self):
        # keep the argument names across processes (a sweep's workers)
        return _rebuild_error, (type(self), str(self), self.arguments)


def _rebuild_error(cls, message: str, arguments: tuple):
    return cls(message, arguments=arguments)


class ParameterError(RigError, ValueError):
    """A parameter is out of its allowed range.

    The message names the parameter, the value given, its unit and the allowed
    range, e.g. ``ki = -3 N/m is out of range: must be finite and > 0``.

    A library message names Python arguments, never command-line flags:
    ``dt = 0.5 s``, ``engine="lti"``, ``a smaller max_error``. ``arguments``
    lists the argument names the message mentions; the command line
    (:func:`rig.cli.messages.translate`) rewrites each into the flag the user
    typed: a bare ``dt`` becomes ``--dt``, ``engine="lti"`` (double quotes:
    a value to use) becomes ``--engine lti`` and ``seed=x`` or ``dt='auto'``
    (a repr: the value as given) becomes ``--seed = 'x'`` with the text typed. Names written ``name=`` are found
    without being listed; a listed name is rewritten wherever it stands as a
    word, so a message that lists ``engine`` does not also say "the lti engine".

    Parameters
    ----------
    message : str
        What was wrong and what is allowed.
    arguments : sequence of str, optional
        Python argument names the message mentions (``("dt", "max_error")``).

    Examples
    --------
    >>> err = ParameterError("dt = 0.5 s is out of range; allowed: dt <= 0.001 s",
    ...                      arguments=("dt",))
    >>> err.arguments
    ('dt',)
    """



class DivergenceError(RigError, RuntimeError):
    """The engine produced non-finite or exploding values, or warned of instability."""


class OutputError(RigError, OSError):
    """An output could not be written while writing (disk full, ...): exit status 1."""


class CheckFailed(RigError):
    """A verification, regression or identification did not pass: exit status 1."""


def check_range(name: str, value: float, unit: str, *, low: float = 0.0,
                low_inclusive: bool = False, allow_inf: bool = False) -> float:
    """Validate a scalar physical parameter and return it as float.

    Parameters
    ----------
    name : str
        Parameter name as the user knows it (``"ki"``, ``"dt"``).
    value : float
        The value, in ``unit``.
    unit : str
        Unit of ``value`` as printed in the message (``"N/m"``).
    low : float
        Lower bound of the allowed range.
    low_inclusive : bool
        Whether ``value == low`` is allowed.
    allow_inf : bool
        Whether ``+inf`` is allowed (the isometric external spring).

    Raises
    ------
    ParameterError
        With the parameter, value, unit and allowed range in the message.
    """
    op = ">=" if low_inclusive else ">"
    rng = f"{op} {low:g}" + (" (inf allowed)" if allow_inf else " and finite")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ParameterError(
            f"{name} = {value!r} is not a number; allowed range: {rng} {unit}",
            arguments=(name,)) from None
    bad = v != v or (v == float("inf") and not allow_inf) or v == float("-inf")
    bad = bad or (v < low) or (v == low and not low_inclusive)
    if bad:
        raise ParameterError(
            f"{name} = {v:g} {unit} is out of range; allowed: {rng} {unit}", arguments=(name,))
    return v
