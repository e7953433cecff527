"""Identify from a lever: the imposed length and the stimuli as two inputs (issue 24).

``rig.identify.identify`` sends recordings with a length channel here
(:func:`identify_lever`). The flow, top to bottom::

    inputs   -> design: which regime (five, passive, isometric), refusals
    start    -> start: linear least squares over a grid of the two rates
    fit      -> fit: least squares in log space, Jacobian intervals, lack of fit
    answer   -> answer: estimates or nulls with reasons, diagnostics, the result

* :mod:`.model` - the sampled model F = Hx X + Hu U + F0 (closed form, or MuJoCo's lever map)
* :mod:`.design` - what the recordings identify, what is refused, the fit's view of each
* :mod:`.start` - starting values: linear solves over a grid of alpha and beta
* :mod:`.fit` - the least-squares fit, its intervals and its lack-of-fit test
* :mod:`.freq` - the frequency method: the five parameters fitted to Hx and Hu (rig.analysis.lpm2)
* :mod:`.freq_model` - Hx and Hu as the record's samples see them (first-order hold, or the lever map)
* :mod:`.answer` - :func:`identify_lever`: the estimates, the diagnostics, the result
* :mod:`.result` - :class:`LeverIdentifyResult`, whose ``plot`` draws the model over the force
"""

from rig.identify.lever.answer import identify_lever as identify_lever
from rig.identify.lever.design import check_lever_options as check_lever_options
from rig.identify.lever.result import LeverIdentifyResult as LeverIdentifyResult

__all__ = ["LeverIdentifyResult", "check_lever_options", "identify_lever"]
