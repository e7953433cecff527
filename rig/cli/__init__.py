"""The ``rig`` command: a thin layer over the Python API.

One module per command (``twitch``, ``response``, ``verify``, ``reproduce``,
``render``, ``regress``, ``identify``), one for the shared options
(:mod:`rig.cli.options`) and one for outputs and streams
(:mod:`rig.cli.output`), so every command gets the same guarantees; the
exit-code contract lives in :mod:`rig.cli.app`. Importing this package is
cheap: the heavy modules load inside :func:`main`, where Ctrl-C is handled.
"""

import os as _os
import signal as _signal
import sys as _sys


def _exit_quietly(signum, frame):  # pragma: no cover - exits the process
    """Before main() runs nothing has been written: leave at once, no traceback."""
    _os._exit(128 + signum)


# Started as the ``rig`` script or ``python -m rig.cli``: a signal during start-up
# (the imports of numpy and mujoco take ~1 s) exits 130/143 quietly; main()
# then installs the handlers that clean up. SIGTERM's comes last: a caught SIGTERM
# (/proc/<pid>/status, SigCgt) tells tests/cli/test_cli_failures.py both are in place.
if _os.path.basename(_sys.argv[0] if _sys.argv else "") in ("rig", "-m"):
    for _s in (_signal.SIGINT, _signal.SIGTERM):
        try:
            _signal.signal(_s, _exit_quietly)
        except ValueError:
            pass

from rig.cli.app import build_parser
from rig.cli.app import console
from rig.cli.app import main
