"""The ``rig`` command: a thin layer over the Python API.

One module per command (``twitch``, ``response``, ``verify``, ``reproduce``,
``render``, ``regress``, ``identify``), one for the shared options
(:mod:`rig.cli.options`) and one for outputs and streams
(:mod:`rig.cli.output`), so every command gets the same guarantees; the
exit-code contract lives in :mod:`rig.cli.app`. Importing this package is
cheap: the heavy modules load inside :func:`main`, where Ctrl-C is handled.
"""

from .app import build_parser  # noqa: F401
from .app import console  # noqa: F401
from .app import main  # noqa: F401
