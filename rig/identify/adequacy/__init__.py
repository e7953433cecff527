"""Whether an answer can be trusted: the checks and tests of adequacy.

* :mod:`rig.identify.adequacy.checks` - lack of fit against the measured noise,
  clipping, implausible delays, noise shared between recordings;
* :mod:`rig.identify.adequacy.rule` - the one verdict from every test, at one
  family-wise level;
* :mod:`rig.identify.adequacy.damage` - the force itself: clipped, or its spectrum mirrored;
* :mod:`rig.identify.adequacy.nested` - the joint model against free
  per-recording Eq. (8) fits (an extra-sum-of-squares test against the measured noise);
* :mod:`rig.identify.adequacy.shared_beta` - is beta one rate for every load
  (nested fits, the same test);
* :mod:`rig.identify.adequacy.score` - the score test along the nonlinear variants'
  directions (what a bent element adds that no linear parameter takes);
* :mod:`rig.identify.adequacy.stepped_residual` - a rig recording with the rig's step
  error taken out (the stepped model's residual, on which its tests are run);
* :mod:`rig.identify.adequacy.linearity` - the nonlinear distortion of each
  periodic-design recording (the meter of :mod:`rig.analysis.bla`) and the
  linear band it leaves.
"""
