"""Identification: a muscle's parameters from recordings, with honest 95 % intervals.

``rig.identify(inputs, ...)`` calls :func:`rig.identify.api.identify` (the
package itself is callable, so that ``rig.identify`` is the function whether
or not ``rig.identify``'s modules were imported first); ``rig identify`` is
the command over it. The flow, top to bottom::

    inputs, options  -> door: as_input, check_options (refused before any work)
    each recording   -> prepare: spectrum, start, Eq. (8) fit   (methods.eq8_fit)
    all recordings   -> answer: the exact model's joint fit     (methods.joint)
    can it be used?  -> adequacy: lack of fit, delays, one beta, linearity
    the answer       -> result (paper's lines beside it); or sysid/ from it
    a length channel -> lever/: the lever's time method instead (both inputs)

Public names, one per line below; the modules hold the rest:

* :mod:`rig.identify.api` - :func:`identify` (``check_options``, :func:`as_input` from the door)
* :mod:`rig.identify.door` - identify's arguments and inputs, checked before any work
* :mod:`rig.identify.prepare` - the per-recording stage (spectrum, start, Eq. 8 fits)
* :mod:`rig.identify.answer` - one method's answer (estimates, diagnostics, verdict)
* :mod:`rig.identify.joint_answer` - what the loads determine, and the joint fit run on them
* :mod:`rig.identify.stepped` - a rig recording's own step error out of the answer (the
  stepped model's fit)
* :mod:`rig.identify.paper` - the paper's straight lines (Figs. 2-3) beside it
* :mod:`rig.identify.methods` - the freq and time fits (residual, Eq. 8, joint)
* :mod:`rig.identify.adequacy` - the adequacy rule: lack of fit, nested tests (joint vs free,
  shared beta), linearity, clipping, delays, shared noise
* :mod:`rig.identify.sysid` - the rig's MuJoCo model in the loop (extra ``[sysid]``)
* :mod:`rig.identify.fixed` - the parameters and the one check of ``fix``
* :mod:`rig.identify.result` - the result dataclasses and the JSON
* :mod:`rig.identify.drawing` - the figures a result draws (``IdentifyResult.plot``)
* :mod:`rig.identify.synthetic` - lab-like recordings from the exact model
* :mod:`rig.identify.lever` - lever recordings (length imposed, and stimuli): the
  time method on F = Hx X + Hu U, all five parameters from one preparation
* :mod:`rig.identify.variants` - the linear model against its nonlinear variants
  (``--variants``): each variant's strength fitted with the five, compared by
  likelihood ratio and BIC

Below it: the inputs (:mod:`rig.io.inputs`, :mod:`rig.io.nwb`), the local
polynomial spectrum (:mod:`rig.analysis.lpm`), the exact sampled model
(:mod:`rig.theory.sampled`); above it, the report (:mod:`rig.output.identify_report`).

Examples
--------
Two 8 s lab-like recordings (5 % noise) under a spring and the clamp:

>>> import rig
>>> from rig.identify import synthetic_recording
>>> truth = rig.Muscle.from_paper_units(ki=500, kp=200, B=9, C=1000, beta=40)
>>> recs = [synthetic_recording(truth, ld, duration_s=8, seed=i, noise_fraction=0.05)
...         for i, ld in enumerate([rig.Load.from_paper_units(ke=30), rig.Load.isometric()])]
>>> res = rig.identify(recs)
>>> round(res.muscle.to_paper_units()["beta"])
40
"""

import sys as _sys
import types as _types

from rig.identify.api import as_input as as_input
from rig.identify.api import identify as identify
from rig.identify.result import IdentifyResult as IdentifyResult
from rig.identify.synthetic import synthetic_recording as synthetic_recording
from rig.io.input_recording import InputRecording as InputRecording
from rig.io.inputs import load_inputs as load_inputs

__all__ = [
    "IdentifyResult",
    "InputRecording",
    "as_input",
    "identify",
    "load_inputs",
    "synthetic_recording",
]


class _CallablePackage(_types.ModuleType):
    """``rig.identify`` is the package and, called, :func:`rig.identify.api.identify`."""

    def __call__(self, inputs, **kwargs):
        """``rig.identify(inputs, ...)``: :func:`rig.identify.api.identify` (its parameters)."""
        return identify(inputs, **kwargs)


_sys.modules[__name__].__class__ = _CallablePackage
