"""Library messages in the command line's words: Python arguments become the flags typed.

The library names its arguments (``dt = 0.5 s``, ``engine="lti"``,
``seed=x``; :class:`rig.errors.ParameterError` lists them in ``arguments``);
a command's user typed flags. :func:`translate` rewrites each named
argument that the command has a flag for:

* ``name="text"`` (double quotes: a value to use) -> ``--flag text``;
* ``name=value`` or ``name='text'`` (a repr: the value as given) ->
  ``--flag = 'typed'``, the text the user typed for that flag;
* a bare ``name`` -> ``--flag``, for the names listed in ``arguments`` only
  (not inside a formula such as ``(ki+kp)*dt^2``): a name found as
  ``name=`` alone may stand as an ordinary word elsewhere ("the lti engine").

A message that already names flags, or names no argument, is left as it is.

Where a flag takes the lab's units and the library SI (:data:`LAB_UNITS`:
``rig protocol``'s ``--amplitude`` and ``--rms`` in mm, ``--velocities`` in
mm/s, ``--forces`` in mN; the library's m, m/s, N), a message naming one of
them is written in the lab's units (:func:`in_lab_units`): the flag's own
value as typed (``--rms = '30'``, a list ``--velocities = '10,-10'``) and
every other length, velocity or force in mm, mm/s, mN.
"""

from __future__ import annotations

import re

#: Python argument names whose flag is not the name itself (others: ``dt`` -> ``--dt``).
PYTHON_TO_DEST = {
    "duration_s": "duration",
    "tail_s": "tail",
    "rate_hz": "rate",
    "nthread": "threads",
    "noise_fraction": "noise",
}

#: Flags typed in the lab's units: flag -> the quantity's suffixes, in SI per unit (a bare
#: number first; ``--forces`` needs its unit, a percent is a fraction of the isometric force).
LAB_UNITS = {
    "--amplitude": {"": 1e-3, "mm": 1e-3, "m": 1.0},
    "--rms": {"": 1e-3, "mm": 1e-3, "m": 1.0},
    "--velocities": {"": 1e-3, "mm/s": 1e-3, "m/s": 1.0},
    "--forces": {"mn": 1e-3, "n": 1.0, "g": 9.80665e-3},
}
#: The library's SI units -> the lab's, with the factor (lab per SI).
_SI_TO_LAB = {"m/s": ("mm/s", 1e3), "m": ("mm", 1e3), "N": ("mN", 1e3)}
_NUM = r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?"
_SI_QUANTITY = re.compile(rf"(?<![\w.])({_NUM}) (m/s|m|N)(?![\w/*^])")
_ITEM = re.compile(rf"^\s*({_NUM})\s*(.*?)\s*$")

_ASSIGNED = re.compile(r"(?<![\w.\-'\"])([A-Za-z_]\w*)=(?=\S)")


def option_strings(parser) -> dict[str, str]:
    """``dest -> '--flag'`` for a command's parser (its first long option)."""
    out: dict[str, str] = {}
    for a in getattr(parser, "_actions", ()):
        long = [s for s in a.option_strings if s.startswith("--")]
        if long and a.dest not in out:
            out[a.dest] = long[0]
    return out


def translate(message: str, arguments=(), *, flags: dict[str, str], typed=None) -> str:
    """``message`` with each Python argument it names written as the command's flag.

    Parameters
    ----------
    message : str
        A library message (:class:`rig.errors.ParameterError`).
    arguments : sequence of str
        The argument names it lists; names written ``name=`` are added.
    flags : dict
        ``dest -> '--flag'`` of the command (:func:`option_strings`).
    typed : argparse.Namespace, optional
        The parsed options: ``name=value`` shows the text typed for the flag.

    Examples
    --------
    >>> translate('dt = 0.5 s; allowed: dt <= 0.001 s, dt="auto"', ("dt",),
    ...           flags={"dt": "--dt"})
    '--dt = 0.5 s; allowed: --dt <= 0.001 s, --dt auto'
    """
    listed, lab = set(arguments), {}
    names = list(dict.fromkeys([*arguments, *_ASSIGNED.findall(message)]))
    for name in names:
        dest = PYTHON_TO_DEST.get(name, name)
        flag = flags.get(dest)
        if flag is None:
            continue
        n = re.escape(name)
        message = re.sub(rf'(?<![\w.\-]){n}="([^"]*)"', rf"{flag} \1", message)
        text = getattr(typed, dest, None) if typed is not None else None

        def given(m, _flag=flag, _text=text):
            return f"{_flag} = {_text!r}" if isinstance(_text, str) else f"{_flag} = {m.group(1)}"

        message = re.sub(rf"(?<![\w.\-]){n}=('[^']*'|[^\s,;:)]+)", given, message)
        if name in listed:
            message = re.sub(rf"(?<![\w.\-*/^+'\"]){n}(?![\w(=*^/+'\"])", flag, message)
        if flag in LAB_UNITS:
            lab[flag] = text
    return in_lab_units(message, lab) if lab else message


def _item_si(text: str, suffixes: dict) -> float | None:
    m = _ITEM.match(text)
    factor = suffixes.get(m.group(2).lower()) if m else None
    return None if factor is None else float(m.group(1)) * factor


def in_lab_units(message: str, typed: dict) -> str:
    """``message`` (its flags already written) in the lab's units of :data:`LAB_UNITS`.

    Parameters
    ----------
    message : str
        A library message whose arguments are already the flags.
    typed : dict
        ``'--flag' -> the text typed`` (None: not known) for the lab-unit flags it names.

    Examples
    --------
    >>> in_lab_units("--rms = 0.03 m is out of range; allowed: 0 < --rms <= 0.00471405 m",
    ...              {"--rms": "30"})
    "--rms = '30' is out of range; allowed: 0 < --rms <= 4.71405 mm"
    """
    for flag, text in typed.items():
        if not isinstance(text, str):
            continue
        f = re.escape(flag)
        # a list as the library got it: the list typed (its items in their own units)
        message = re.sub(rf"{f} = \[[^\]]*\](?: (?:m/s|m|N|\(of the force at release\)))?",
                         lambda m, _flag=flag, _text=text: f"{_flag} = {_text!r}", message)
        items = [p.strip() for p in text.split(",")]

        def one(m, _flag=flag, _items=items, _suffixes=LAB_UNITS[flag]):
            si = float(m.group(1))
            for item in _items:                 # the item typed that is this value (6 digits)
                v = _item_si(item, _suffixes)
                if v is not None and abs(v - si) <= 1e-5 * max(abs(si), 1e-300):
                    return f"{_flag} = {item!r}"
            return m.group(0)
        message = re.sub(rf"{f} = ({_NUM}) (?:m/s|m|N)(?![\w/*^])", one, message)

    def lab(m):
        unit, factor = _SI_TO_LAB[m.group(2)]
        return f"{float(m.group(1)) * factor:g} {unit}"
    return _SI_QUANTITY.sub(lab, message)
