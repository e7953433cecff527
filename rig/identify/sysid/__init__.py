"""The rig's MuJoCo model in the loop, through ``mujoco.sysid`` (extra ``[sysid]``).

``rig.identify(inputs, method="sysid", delay=...)`` starts it from the
frequency method's answer; :func:`identify_sysid` runs it alone. Public
names, one per line; the modules hold the rest:

* :mod:`rig.identify.sysid.fit` - :func:`identify_sysid` and :class:`SysidResult`:
  the staged fit and its report;
* :mod:`rig.identify.sysid.plan` - where samples and stimuli fall on the
  simulation grid;
* :mod:`rig.identify.sysid.spec` - the rig's spec as the fit builds it, its states
  and parameters;
* :mod:`rig.identify.sysid.model` - the recordings as mujoco.sysid residuals:
  rollouts, projection, the optimizer;
* :mod:`rig.identify.sysid.ident` - covariance, rank and the reasons for nulls.
"""

from rig.identify.sysid.fit import DEFAULT_MAX_ITER as DEFAULT_MAX_ITER
from rig.identify.sysid.fit import SysidResult as SysidResult
from rig.identify.sysid.fit import identify_sysid as identify_sysid

__all__ = ["DEFAULT_MAX_ITER", "SysidResult", "identify_sysid"]
