"""The rig's MuJoCo model in the loop, through ``mujoco.sysid`` (extra ``[sysid]``).

``rig.identify(inputs, method="sysid", delay=...)`` starts it from the
frequency method's answer; :func:`identify_sysid` runs it alone. Public
names, one per line; the modules hold the rest:

* :mod:`rig.identify.sysid.fit` - :func:`identify_sysid` and :class:`SysidResult`:
  the staged fit and its report;
* :mod:`rig.identify.sysid.plan` - where samples and stimuli fall on the
  simulation grid;
* :mod:`rig.identify.sysid.model` - the model as mujoco.sysid sees it: builder,
  rollouts, residual;
* :mod:`rig.identify.sysid.ident` - covariance, rank and the reasons for nulls.
"""

from rig.identify.sysid.fit import DEFAULT_MAX_ITER as DEFAULT_MAX_ITER
from rig.identify.sysid.fit import SysidResult as SysidResult
from rig.identify.sysid.fit import identify_sysid as identify_sysid

__all__ = ["DEFAULT_MAX_ITER", "SysidResult", "identify_sysid"]
