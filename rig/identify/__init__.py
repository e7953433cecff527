"""``rig identify``: a muscle's parameters from recordings, with honest 95 % intervals.

Public names, one per line; the modules hold the rest:

* :mod:`.inputs` - rig NPZ/CSV, lab CSV, TOML manifests -> InputRecording
* :mod:`.nwb` - NWB files (optional extra [nwb])
* :mod:`.engine` - the exact sampled model response (DFT domain)
* :mod:`.core` - the weighted transient-free residual, Levenberg-Marquardt
* :mod:`.spectral` - local polynomial frequency response, coherence, noise
* :mod:`.single` - per-recording Eq. (8) fit (rates, G0, delay, sign)
* :mod:`.joint` - the exact joint fit across loads (ki, kp, B, C, beta, k)
* :mod:`.paper` - the paper's straight lines (Figs. 2-3)
* :mod:`.api` - :func:`identify` (per-recording stage)
* :mod:`.method` - one method's answer (identifiability, joint fit, estimates)
* :mod:`.result` - the result dataclasses and the JSON
* :mod:`.report` - identify.json, report.md and figures
* :mod:`.synthetic` - lab-like recordings from the exact model
"""

from rig.identify.api import identify
from rig.io.inputs import InputRecording
from rig.io.inputs import load_inputs
from rig.identify.result import IdentifyResult
from rig.identify.synthetic import synthetic_recording

__all__ = [
    "IdentifyResult",
    "InputRecording",
    "identify",
    "load_inputs",
    "synthetic_recording",
]
