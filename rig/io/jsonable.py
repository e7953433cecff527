"""The one JSON sanitiser: what the rig writes as JSON, made of Python's own values.

Every JSON document the rig gives (a command's ``--json`` line and files,
:meth:`rig.identify.IdentifyResult.to_dict`) goes through :func:`jsonable`:
JSON has no infinity, NaN, numpy scalar or array, and no non-string key.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

__all__ = ["jsonable"]


def jsonable(obj):
    """A JSON-safe copy of ``obj``.

    Dict keys become strings (``str``, as :func:`json.dumps` writes a number
    key), tuples and arrays lists, numpy scalars Python ones, non-finite
    floats None (JSON's ``null``: an unbounded end, an undefined ratio) and
    paths strings; anything else is returned as it is.

    Examples
    --------
    >>> jsonable({"ci95": (np.float64(1.5), np.inf), 3: np.arange(2), "ok": np.bool_(True)})
    {'ci95': [1.5, None], '3': [0, 1], 'ok': True}
    """
    if isinstance(obj, dict):
        return {k if isinstance(k, str) else str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        v = float(obj)
        return v if math.isfinite(v) else None
    if isinstance(obj, Path):
        return str(obj)
    return obj
