"""The ``rig`` command: a thin layer over the Python API.

One module per command, one for the shared options and one for outputs and
streams, so every command gets the same guarantees. Importing this package is
cheap: the heavy modules load inside :func:`main`, where Ctrl-C is handled.

* :mod:`.app` - the entry point: parser, signals and the exit-code contract;
* :mod:`.options` - the options every command shares, parsed and validated first;
* :mod:`.messages` - library messages in the command line's words (flags for arguments);
* :mod:`.output` - all-or-nothing outputs, one lock per output folder, safe streams;
* :mod:`.run` - what the experiment commands share around their one library call;
* :mod:`.progress` - the progress bar on stderr;
* :mod:`.provenance` - the command line recorded in every JSON the rig writes;
* :mod:`.twitch` - ``rig twitch``: one stimulus against Eq. (7);
* :mod:`.response` - ``rig response``: the frequency response, fitted with Eq. (8);
* :mod:`.verify` - ``rig verify``: the engine against the closed form;
* :mod:`.reproduce` - ``rig reproduce``: the paper's figures, Table 1 and Partridge's;
* :mod:`.regress` - ``rig regress``: the engine against the exact discrete map;
* :mod:`.identify` - ``rig identify``: a muscle's parameters from recordings;
* :mod:`.render` - ``rig render``: a video of a twitch, a train or a Recording;
* :mod:`.sweep` - ``rig sweep``: grids and Monte Carlo studies on Dask;
* :mod:`.sweep_tasks` - a SPEC's cells as library calls, their option words parsed once;
* :mod:`.protocol` - ``rig protocol NAME``: the lab's protocols (work loop, tetanus, ...), and
  ``rig protocol --from FILE.ddf``: a lab's program replayed;
* :mod:`.analyze` - ``rig analyze FILE...``: the classic analyses on a lab's files;
* :mod:`.protocol_options` - its options: lengths in mm, percents, comma lists;
* :mod:`.protocol_fv` - the options of its isovelocity, isotonic and impedance protocols;
* :mod:`.sweep_identify` - ``task = "identify"`` in a sweep SPEC: recordings in memory, then identify;
* :mod:`.sweep_protocol` - ``task = "protocol"`` in a sweep SPEC: a cell is ``rig protocol NAME``.

``python -m rig.cli`` (``__main__``) is the same as the ``rig`` command.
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
