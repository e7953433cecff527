"""Small shims over differences between the MuJoCo versions the rig supports.

MuJoCo 3.7.0 turned a tendon's ``stiffness`` and ``damping`` in ``MjSpec``
from one float into an array (the first entry is the linear coefficient the
rig uses; the others default to 0). Before 3.7.0 both are plain floats, and
``add_tendon(stiffness=[...])`` is refused. The functions here write the
linear coefficient through whichever API the installed MuJoCo offers, so the
model builder (:mod:`rig.model.builder`) runs unchanged on 3.3.4 and later
(the floor in pyproject.toml).

Older versions are not covered: 3.3.0-3.3.3 lack ``MjSpec.delete`` (the
isometric clamp needs it), 3.2.1 lacks the MjSpec editing calls, and 3.2.0
also rejects the MJCF flag ``autoreset`` (docs/maintaining.md).
"""

from __future__ import annotations

import mujoco
import numpy as np

#: MuJoCo integrator names the rig may offer, lower case -> mjtIntegrator member.
#: ``discrete`` exists only in later 3.x and in 4.x (absent in 3.7.0).
_INTEGRATOR_MEMBERS = {
    "euler": "mjINT_EULER",
    "rk4": "mjINT_RK4",
    "implicit": "mjINT_IMPLICIT",
    "implicitfast": "mjINT_IMPLICITFAST",
    "discrete": "mjINT_DISCRETE",
}


def available_integrators() -> dict:
    """Integrators of the installed MuJoCo, lower-case name -> ``mjtIntegrator``.

    Build integrator tables from this instead of naming enum members directly,
    so that importing the rig does not fail on a MuJoCo without one of them.
    """
    return {name: getattr(mujoco.mjtIntegrator, member)
            for name, member in _INTEGRATOR_MEMBERS.items()
            if hasattr(mujoco.mjtIntegrator, member)}


def _get_linear(tendon, attr: str) -> float:
    return float(np.ravel(getattr(tendon, attr))[0])


def _set_linear(tendon, attr: str, value: float) -> None:
    current = getattr(tendon, attr)
    if np.ndim(current) == 0:            # MuJoCo < 3.7.0: a scalar
        setattr(tendon, attr, float(value))
    else:                                # MuJoCo >= 3.7.0: an array, [0] is linear
        current[0] = float(value)


def set_tendon_stiffness(tendon, value: float) -> None:
    """Set a spec tendon's (linear) stiffness, N/m, on any supported MuJoCo.

    Parameters
    ----------
    tendon : mujoco.MjsTendon
        A tendon of an ``MjSpec`` (from ``spec.tendon(name)`` or
        ``spec.add_tendon()``).
    value : float
        Stiffness, N/m (fixed tendon on slider joints).

    Examples
    --------
    >>> import mujoco
    >>> t = mujoco.MjSpec().add_tendon(name="k")
    >>> set_tendon_stiffness(t, 5.0)
    >>> float(np.ravel(t.stiffness)[0])
    5.0
    """
    _set_linear(tendon, "stiffness", value)


def tendon_stiffness(tendon) -> float:
    """A spec tendon's (linear) stiffness, N/m, on any supported MuJoCo."""
    return _get_linear(tendon, "stiffness")


def tendon_damping(tendon) -> float:
    """A spec tendon's (linear) damping, N*s/m, on any supported MuJoCo."""
    return _get_linear(tendon, "damping")


def set_tendon_damping(tendon, value: float) -> None:
    """Set a spec tendon's (linear) damping, N*s/m, on any supported MuJoCo.

    Parameters
    ----------
    tendon : mujoco.MjsTendon
        A tendon of an ``MjSpec``.
    value : float
        Damping, N*s/m.
    """
    _set_linear(tendon, "damping", value)
