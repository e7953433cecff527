"""Build the rig's lever model: the muscle with its length imposed (length control).

A dual-mode lever in length mode moves the muscle's free end along a commanded
program x(t) and measures the force. Here the lever is a *mocap* body: its
position is not a degree of freedom but an input, set before each step (by
``mujoco.rollout`` through ``control_spec = mjSTATE_CTRL | mjSTATE_MOCAP_POS``,
:mod:`rig.engines.lever`), so x follows the program exactly, with no servo
error. The series spring ki is a *spatial* tendon from a site on the lever to a
site on the contractile node: its length is the distance between the two
sites, so its spring acts on x1 with the lever's position entering as data.

The rest is the existing model (:func:`rig.model.builder.build_spec`, isometric
form, so the load slider and its elements are deleted): the contractile node
x1, the parallel spring kp and the dashpot B on it, and the active state
(``filterexact`` actuator, gain C, time constant 1/beta). No external load.

Alternatives not taken (issue 22): an equality to a mocap body is a soft
constraint (``solref``), so x would lag the command; a ``joint`` equality's
``polycoef`` is a constant, not a program; a ``position`` servo is a spring
to the command whose error is never zero and whose stiffness joins the node
mass rule.

Geometry (world x, metres): the contractile node at ``NODE_X0_M`` = 0.05 (as in
``models/muscle.xml``), the lever at ``LEVER_X0_M + x`` = 0.10 + x, where the load
node sits in the existing model. The spring's length is
L = (LEVER_X0_M + x) - (NODE_X0_M + x1) and its rest length L0 the same at
x = x1 = 0 (MuJoCo's ``springlength = -1``: the length at qpos0), so
x2 = L - L0 and the force at the lever is ki*x2 (the paper's Eq. 20, f = ki*x2).
A distance has no sign: L must stay positive, so |x| is held to
``LEVER_RANGE_M`` (0.02 m, against L0 = 0.05 m).

Node mass: the contractile node keeps the rig's rule, m1 = (ki + kp)*dt**2
(:func:`rig.model.builder.node_masses`); the lever has none (a mocap body is
not integrated).

Force mode (:func:`build_force_lever`): the lever commands the force and x
moves. The model is the existing load form (:func:`rig.model.builder.build_spec`
with ``Load(ke=0, M=lever_inertia_kg)``): the load slider x stays, ki stays the
fixed tendon (x - x1), the external spring ke and damper D are deleted, and a
``motor`` actuator ``lever_motor`` on x (gear +1, gain 1, no dynamics) applies
the commanded force, so a positive command stretches the muscle. The load node
carries m2 = max(lever_inertia_kg, ki*dt**2) (the node-mass rule with ke = 0;
0 inertia: the ideal lever). Its equation, m2 x'' = F_cmd - ki*(x - x1), says
the transducer ki*x2 reads the command minus the lever's inertial force m2 x''.
``mujoco.rollout`` drives it with ``control_spec = mjSTATE_CTRL``: per step
``[active_state, lever_motor]``.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from rig.errors import ParameterError, check_range
from rig.model.builder import DEFAULT_DT, INTEGRATORS, RigModel, apply_nonlinearity, \
    build_spec, node_masses
from rig.model.compat import set_tendon_stiffness
from rig.model.params import Load, Muscle

#: Contractile node's world position at x1 = 0, m (its body pos in models/muscle.xml).
NODE_X0_M = 0.05
#: Lever's world position at x = 0, m (where the load node sits in models/muscle.xml).
LEVER_X0_M = 0.10
#: Largest |x| a program may command, m: keeps the spring's length L = 0.05 m + x2
#: well above 0, where a spatial tendon's direction (and so its force) would flip.
LEVER_RANGE_M = 0.02

#: Names of the elements the lever adds (the rest are models/muscle.xml's).
LEVER_BODY = "lever"
LEVER_SITE = "lever_site"
NODE_SITE = "contractile_site"
SERIES_TENDON = "ki_series"
#: Sensors: the lever's world position (framepos, 3 values) and the spring's length.
LEVER_POSITION_SENSOR = "lever_position"
SERIES_LENGTH_SENSOR = "series_length"

#: The state components ``mujoco.rollout`` takes per step under length control, in the
#: order of the control vector (bit order): ctrl (1, the active state), mocap_pos (3).
CONTROL_SPEC = int(mujoco.mjtState.mjSTATE_CTRL) | int(mujoco.mjtState.mjSTATE_MOCAP_POS)

#: Force mode: the motor on the load slider x, and the control components per step,
#: ctrl only: [active_state, lever_motor] (actuator order).
FORCE_MOTOR = "lever_motor"
FORCE_CONTROL_SPEC = int(mujoco.mjtState.mjSTATE_CTRL)


@dataclass(frozen=True, eq=False)
class LeverModel(RigModel):
    """The compiled lever model (a :class:`~rig.model.builder.RigModel` with a mocap lever).

    ``load`` is ``Load.isometric()`` (there is no external load: the lever holds
    x), ``masses.m2`` is nan (the lever is not integrated). ``impulse_control``,
    ``initial_activation`` and ``sensor_slice`` are the RigModel's.

    Attributes
    ----------
    rest_length_m : float
        The series spring's rest length L0 (MuJoCo's ``tendon_lengthspring``), m.
    """

    rest_length_m: float = float("nan")

    @property
    def isometric(self) -> bool:
        """False: the lever moves x (it is isometric only where the program holds x)."""
        return False

    @property
    def mocap_index(self) -> int:
        """Index of the lever in ``MjData.mocap_pos``."""
        bid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, LEVER_BODY)
        return int(self.model.body_mocapid[bid])

    def series_force(self, series_length_m: np.ndarray) -> np.ndarray:
        """Tension of the series spring from its length, N: ki*(L - L0) = ki*x2 (Eq. 20)."""
        return self.muscle.ki * (np.asarray(series_length_m, dtype=float) - self.rest_length_m)


def build_lever_spec(muscle: Muscle, dt: float = DEFAULT_DT,
                     integrator: str = "implicitfast") -> mujoco.MjSpec:
    """The lever model as an ``MjSpec`` (not compiled).

    Parameters
    ----------
    muscle : Muscle
        Parameters (SI).
    dt : float
        Timestep, s (0 < dt <= 1e-3).
    integrator : {"implicitfast", "implicit"}
        MuJoCo integrator: the dashpot B (tendon damping) must be implicit for
        the light contractile node (m1/B ~ 3e-8 s at the default dt).

    Returns
    -------
    mujoco.MjSpec
        models/muscle.xml in its isometric form (load slider deleted), its fixed
        series tendon replaced by a spatial tendon from the mocap lever to the
        contractile node, with the sensors ``lever_position`` and ``series_length``.

    Raises
    ------
    ParameterError
        An integrator outside ``INTEGRATORS`` (euler and rk4 would need the heavier
        node of rig.model.builder.node_masses and are not offered here), or a bad dt.
    """
    if not isinstance(integrator, str) or integrator not in INTEGRATORS:
        raise ParameterError(f"integrator = {integrator!r} is not supported by the lever; "
                             f"allowed: {', '.join(INTEGRATORS)}", arguments=("integrator",))
    spec = build_spec(muscle, Load.isometric(), dt, integrator)
    spec.delete(spec.tendon(SERIES_TENDON))      # the isometric clamp's fixed ki on x1
    node = spec.body("contractile_node")
    node.add_site(name=NODE_SITE, pos=[0.0, 0.0, 0.0], size=[0.001, 0.001, 0.001])
    lever = spec.worldbody.add_body(name=LEVER_BODY, pos=[LEVER_X0_M, 0.0, 0.0], mocap=True)
    lever.add_site(name=LEVER_SITE, pos=[0.0, 0.0, 0.0], size=[0.001, 0.001, 0.001])
    lever.add_geom(name="lever_marker", type=mujoco.mjtGeom.mjGEOM_BOX,
                   size=[0.006, 0.006, 0.006], contype=0, conaffinity=0, group=1, mass=0.0,
                   rgba=[0.2, 0.7, 0.4, 1.0])
    ki = spec.add_tendon(name=SERIES_TENDON, springlength=[-1.0, -1.0])  # -1: L0 at qpos0
    set_tendon_stiffness(ki, muscle.ki)
    ki.wrap_site(LEVER_SITE)
    ki.wrap_site(NODE_SITE)
    spec.add_sensor(name=LEVER_POSITION_SENSOR, type=mujoco.mjtSensor.mjSENS_FRAMEPOS,
                    objtype=mujoco.mjtObj.mjOBJ_SITE, objname=LEVER_SITE)
    spec.add_sensor(name=SERIES_LENGTH_SENSOR, type=mujoco.mjtSensor.mjSENS_TENDONPOS,
                    objtype=mujoco.mjtObj.mjOBJ_TENDON, objname=SERIES_TENDON)
    return spec


def build_lever(muscle: Muscle, dt: float = DEFAULT_DT, integrator: str = "implicitfast",
                nonlinearity=None) -> LeverModel:
    """Build and compile the lever model (see :func:`build_lever_spec`).

    ``nonlinearity`` (a :class:`rig.model.nonlinearity.Nonlinearity`, checked by
    the caller for the lever) is written into the model as the spring/mass
    rig's is (:func:`rig.model.builder.apply_nonlinearity`); None: linear.

    Examples
    --------
    >>> import rig
    >>> lever = build_lever(rig.preset("plantaris"))
    >>> round(lever.rest_length_m, 12), lever.model.nmocap, lever.model.nu
    (0.05, 1, 1)
    """
    iso = Load.isometric()
    spec = build_lever_spec(muscle, dt, integrator)
    if nonlinearity is not None:
        apply_nonlinearity(spec, muscle, iso, nonlinearity, dt)
    model = spec.compile()
    tid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_TENDON, SERIES_TENDON)
    lo, hi = model.tendon_lengthspring[tid]
    if lo != hi:                                   # a dead band would not be a spring ki*x2
        raise RuntimeError(f"series spring rest lengths {lo!r} != {hi!r}")
    return LeverModel(model=model, muscle=muscle, load=iso, dt=dt, integrator=integrator,
                      masses=node_masses(muscle, iso, dt, integrator),
                      rest_length_m=float(lo),
                      **({} if nonlinearity is None else {"nonlinearity": nonlinearity}))


# --------------------------------------------------------------------------- force mode

@dataclass(frozen=True, eq=False)
class ForceLeverModel(RigModel):
    """The compiled force-mode lever (a :class:`~rig.model.builder.RigModel` with a motor on x).

    ``load`` is ``Load(ke=0, M=lever_inertia_kg)``; ``masses.m2`` the lever node's
    mass max(lever_inertia_kg, ki*dt**2), kg.

    Attributes
    ----------
    lever_inertia_kg : float
        The lever's own inertia (as a mass on x) asked for, kg; 0 is the ideal lever.
    """

    lever_inertia_kg: float = 0.0

    @property
    def isometric(self) -> bool:
        """False: x moves under the commanded force."""
        return False

    @property
    def motor_index(self) -> int:
        """Index of the lever's motor in ``MjData.ctrl``."""
        return int(mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_ACTUATOR, FORCE_MOTOR))

    def joint_address(self, name: str) -> tuple[int, int]:
        """(qpos, qvel) addresses of the slider ``name`` ("x1" or "x")."""
        jid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, name)
        return int(self.model.jnt_qposadr[jid]), int(self.model.jnt_dofadr[jid])


def check_lever_inertia(lever_inertia_kg) -> float:
    """Validate the lever's inertia, kg (None: 0, the ideal lever; else finite and >= 0)."""
    if lever_inertia_kg is None:
        return 0.0
    return check_range("lever_inertia_kg", lever_inertia_kg, "kg", low=0.0, low_inclusive=True)


def build_force_spec(muscle: Muscle, dt: float = DEFAULT_DT, integrator: str = "implicitfast",
                     lever_inertia_kg: float | None = None) -> mujoco.MjSpec:
    """The force-mode lever as an ``MjSpec`` (not compiled).

    Parameters
    ----------
    muscle : Muscle
        Parameters (SI).
    dt : float
        Timestep, s (0 < dt <= 1e-3).
    integrator : {"implicitfast", "implicit"}
        MuJoCo integrator (the dashpot B must be implicit, as in length mode).
    lever_inertia_kg : float, optional
        The lever's inertia as a mass on x, kg (>= 0; default None: the ideal
        lever, only the node mass ki*dt**2).

    Returns
    -------
    mujoco.MjSpec
        models/muscle.xml's load form without ke and D, with the motor
        ``lever_motor`` on x and the sensor ``lever_force`` (its actuator force).

    Raises
    ------
    ParameterError
        A bad integrator, dt or lever_inertia_kg.
    """
    if not isinstance(integrator, str) or integrator not in INTEGRATORS:
        raise ParameterError(f"integrator = {integrator!r} is not supported by the lever; "
                             f"allowed: {', '.join(INTEGRATORS)}", arguments=("integrator",))
    inertia = check_lever_inertia(lever_inertia_kg)
    spec = build_spec(muscle, Load(ke=0.0, M=inertia), dt, integrator)
    for name in ("ke_external", "D_external"):
        spec.delete(spec.tendon(name))
    motor = spec.add_actuator(name=FORCE_MOTOR, target="x",
                              trntype=mujoco.mjtTrn.mjTRN_JOINT)
    motor.set_to_motor()
    spec.add_sensor(name="lever_force", type=mujoco.mjtSensor.mjSENS_ACTUATORFRC,
                    objtype=mujoco.mjtObj.mjOBJ_ACTUATOR, objname=FORCE_MOTOR)
    return spec


def build_force_lever(muscle: Muscle, dt: float = DEFAULT_DT, integrator: str = "implicitfast",
                      lever_inertia_kg: float | None = None,
                      nonlinearity=None) -> ForceLeverModel:
    """Build and compile the force-mode lever (see :func:`build_force_spec`).

    ``nonlinearity``: as for :func:`build_lever`.

    Examples
    --------
    >>> import rig
    >>> lever = build_force_lever(rig.preset("plantaris"))
    >>> lever.model.nu, lever.motor_index, lever.masses.m2 == lever.muscle.ki * 2e-5 ** 2
    (2, 1, True)
    """
    inertia = check_lever_inertia(lever_inertia_kg)
    load = Load(ke=0.0, M=inertia)
    spec = build_force_spec(muscle, dt, integrator, inertia)
    if nonlinearity is not None:
        apply_nonlinearity(spec, muscle, load, nonlinearity, dt)
    return ForceLeverModel(model=spec.compile(), muscle=muscle, load=load, dt=dt,
                           integrator=integrator, masses=node_masses(muscle, load, dt, integrator),
                           lever_inertia_kg=inertia,
                           **({} if nonlinearity is None else {"nonlinearity": nonlinearity}))
