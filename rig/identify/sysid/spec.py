"""The rig's model as the sysid fit builds it: the fitting spec, its states, its parameters.

``build_model`` of :mod:`.model`'s :class:`~rig.identify.sysid.model.Problem`
is :func:`fitting_spec`: the spec of :func:`rig.model.builder.build_spec` for
the trial muscle and the recording's load, so the node masses follow the
trial ki and kp (``m = k dt**2``, :func:`rig.model.builder.node_masses`) and
nothing of the physics is restated here. Two changes make it fit for a fixed
control signal: the actuator's gain is ``C / (1 - exp(-beta dt))`` and the
control is the number of stimuli, so one stimulus still adds exactly C to the
force (the rig writes the same product as control ``1 / (1 - exp(-beta dt))``
times gain C, which would put beta into the data); and a fixed tendon of no
stiffness, ``-ke x`` (Eq. 6) or for the isometric clamp ``-ki x1`` (``g = ki
x2``, Eq. 20), with a ``tendonpos`` sensor, reads the transducer force in N.
Neither changes the motion. :func:`basis_states` gives the initial states of
the free responses the fit projects out; :func:`muscle_from_x` the muscle of
a log-parameter vector.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from rig.theory import closed_form as cf
from rig.model.compat import set_tendon_stiffness
from rig.errors import ParameterError
from rig.model.builder import build_spec
from rig.model.params import Muscle
from rig.identify.fixed import NAMES
from rig.identify.sysid.plan import Plan

__all__ = ["INTEGRATOR", "SYSID_HINT", "TRANSDUCER", "basis_states", "fitting_spec",
           "import_sysid", "muscle_from_x", "slowest_decay", "state_vector"]

#: The rig's integrator (implicit tendon damping: the light dashpot node is stable).
INTEGRATOR = "implicitfast"
#: How to get mujoco.sysid.
SYSID_HINT = "pip install 'virtual-muscle-rig[sysid]'"
#: Name of the transducer tendon and sensor added to the spec.
TRANSDUCER = "transducer_force"


def import_sysid():
    """``mujoco.sysid``, or a ParameterError naming the extra to install."""
    try:
        import mujoco.sysid as sysid
    except ImportError as exc:
        raise ParameterError(f"method 'sysid' needs mujoco.sysid, which is not installed "
                             f"({exc}); install it with {SYSID_HINT}") from None
    # mujoco.sysid's __init__ swallows a missing dependency of its own and exports nothing
    if not all(hasattr(sysid, n) for n in ("ParameterDict", "ModelSequences", "optimize",
                                           "build_residual_fn")):
        raise ParameterError("method 'sysid' needs mujoco.sysid with its dependencies, which "
                             f"are not all installed; install them with {SYSID_HINT}")
    return sysid


def slowest_decay(muscle: Muscle, load) -> float:
    """Smallest decay rate among the poles of Eq. (7) for ``muscle`` under ``load``, 1/s."""
    try:
        return float(np.min(-np.real(cf.poles(muscle, load))))
    except (ValueError, np.linalg.LinAlgError, ParameterError):
        return math.nan


def muscle_from_x(x: np.ndarray, fixed: dict) -> Muscle:
    """The muscle of a log-parameter vector (free parameters in NAMES order), SI."""
    vals, i = {}, 0
    for n in NAMES:
        if n in fixed:
            vals[n] = fixed[n]
        else:
            vals[n] = float(np.exp(x[i]))
            i += 1
    return Muscle(**vals)


def fitting_spec(muscle: Muscle, load, dt: float) -> mujoco.MjSpec:
    """The rig's spec for ``muscle`` under ``load`` at step ``dt``, fit for sysid (module doc)."""
    spec = build_spec(muscle, load, dt, INTEGRATOR)
    act = spec.actuator("active_state")
    act.gainprm[0] = muscle.C / -math.expm1(-muscle.beta * dt)
    for s in list(spec.sensors):
        spec.delete(s)
    tendon = spec.add_tendon(name=TRANSDUCER)
    set_tendon_stiffness(tendon, 0.0)
    if load.is_isometric:
        tendon.wrap_joint("x1", -muscle.ki)        # g = ki x2 = -ki x1 (x = 0), Eq. (20)
    else:
        tendon.wrap_joint("x", -load.ke)           # g = -ke x, Eq. (6)
    spec.add_sensor(name=TRANSDUCER, type=mujoco.mjtSensor.mjSENS_TENDONPOS,
                    objtype=mujoco.mjtObj.mjOBJ_TENDON, objname=TRANSDUCER)
    return spec


def state_vector(model: mujoco.MjModel, time_s: float, qpos: dict | None = None,
                 qvel: dict | None = None, act: float = 0.0) -> np.ndarray:
    """A ``mjSTATE_FULLPHYSICS`` vector: joint positions/velocities by joint name."""
    data = mujoco.MjData(model)
    data.time = time_s
    data.act[0] = act
    for values, target, adr in ((qpos or {}, data.qpos, model.jnt_qposadr),
                                (qvel or {}, data.qvel, model.jnt_dofadr)):
        for name, v in values.items():
            target[adr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)]] = v
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    out = np.empty(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, data, out, spec)
    return out


def basis_states(model: mujoco.MjModel, muscle: Muscle, plan: Plan, t0: float) -> list:
    """Initial states of the free responses (one unit of each slow state), at ``t0``.

    For a massless, undamped load the x1 response starts with the load node
    at its static balance, ``x = ki x1 / (ki + ke)``, so that only the slow
    mode is excited; the scale of each is immaterial (the fit is linear in them).
    """
    load = plan.rec.load
    out = []
    for b in plan.basis:
        if b == "act":
            out.append(state_vector(model, t0, act=1.0))
        elif b == "x1":
            q = {"x1": 1e-3}
            if not load.is_isometric and "x" not in plan.basis:
                q["x"] = muscle.ki / (muscle.ki + load.ke) * 1e-3
            out.append(state_vector(model, t0, qpos=q))
        elif b == "x":
            out.append(state_vector(model, t0, qpos={"x": 1e-3}))
        else:
            out.append(state_vector(model, t0, qvel={"x": 1e-2}))
    return out
