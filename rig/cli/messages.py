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
    listed = set(arguments)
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
    return message
