"""The lti engine: the exact discrete map of MuJoCo's update, in block-modal form.

* :mod:`.rollout` - the step matrices of the update and :func:`simulate_lti`;
* :mod:`.modal` - the modal form of the map (eigenvectors, power sums);
* :mod:`.blocks` - block means of the logged signals, computed in closed form.

``step_matrices`` here and :func:`rig.theory.discrete_map.step_matrices` are
**deliberately independent** derivations of the same update: the regression
check (``rig regress --engine lti``) holds each to the other and to MuJoCo, which
means something only while they share no code. Do not merge them.
"""

from rig.engines.lti.rollout import lti_form, simulate_lti, step_matrices, stimulus_increment

__all__ = ["lti_form", "simulate_lti", "step_matrices", "stimulus_increment"]
