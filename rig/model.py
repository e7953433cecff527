"""Build the MuJoCo model of the rig from a Muscle and a Load.

There is one physics file, ``models/muscle.xml``; this module loads it as an
``MjSpec``, writes the parameter values into its named elements, chooses the
node masses (see :func:`node_masses`) and compiles it. The isometric condition
(ke -> inf) clamps the load: its slider is deleted, so x = 0 exactly and the
series spring acts on x1 alone.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import mujoco

from .errors import ParameterError, check_range
from .params import Load, Muscle

#: Folder of the MJCF files (override with the environment variable RIG_MODELS_DIR).
MODELS_DIR = Path(os.environ.get("RIG_MODELS_DIR", Path(__file__).resolve().parent.parent / "models"))
#: The physics file.
MUSCLE_XML = MODELS_DIR / "muscle.xml"
#: The rendering scene (includes the physics file).
SCENE_XML = MODELS_DIR / "scene.xml"

#: Default timestep, s. Twitch error ~0.15-0.26 % of peak and phase error
#: ~0.4 deg at 50 Hz (README, "Accuracy"); both fall linearly with dt.
DEFAULT_DT = 2e-5

#: Integrators that handle the stiff dashpot node: tendon damping must be
#: implicit (m1/B ~ 3e-8 s), which rules out Euler (joint damping only) and RK4.
INTEGRATORS = {
    "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
    "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
}

#: Omega*dt of each massless node's own mode (see node_masses).
NODE_OMEGA_DT = 1.0


@dataclass(frozen=True)
class NodeMasses:
    """Masses given to the paper's massless nodes, kg.

    Attributes
    ----------
    m1 : float
        Contractile node (between the parallel group and ki), kg.
    m2 : float
        Load node, kg; equals the load mass M when M is larger than the node
        mass, else the node mass. ``nan`` for the isometric (clamped) load.
    """

    m1: float
    m2: float


def node_masses(muscle: Muscle, load: Load, dt: float) -> NodeMasses:
    """Masses of the two nodes for a timestep.

    Each node gets ``m = k_node * (dt / NODE_OMEGA_DT)**2`` with ``k_node`` the
    sum of the stiffnesses attached to it (ki + kp for node 1, ki + ke for node
    2), so its own mode sqrt(k_node/m) is at 1/dt: the lightest mass that
    semi-implicit Euler (stable for omega*dt < 2) carries with a margin of 2.
    The error of this idealisation is a ringing of amplitude ~ (velocity jump)
    * dt, so it falls with dt at first order like the integration error. The
    load node carries max(M, m_node).

    Parameters
    ----------
    muscle, load : Muscle, Load
        Parameters (SI).
    dt : float
        Timestep, s.
    """
    scale = (dt / NODE_OMEGA_DT) ** 2
    m1 = (muscle.ki + muscle.kp) * scale
    if load.is_isometric:
        return NodeMasses(m1=m1, m2=math.nan)
    return NodeMasses(m1=m1, m2=max(load.M, (muscle.ki + load.ke) * scale))


@dataclass(frozen=True, eq=False)
class RigModel:
    """A compiled model of the rig and what was put into it.

    Attributes
    ----------
    model : mujoco.MjModel
        The compiled model.
    muscle, load : Muscle, Load
        The parameters it was built from (SI).
    dt : float
        Timestep, s.
    integrator : str
        Integrator name (a key of ``INTEGRATORS``).
    masses : NodeMasses
        The node masses used.
    """

    model: mujoco.MjModel
    muscle: Muscle
    load: Load
    dt: float
    integrator: str
    masses: NodeMasses

    @property
    def isometric(self) -> bool:
        """True when the load is clamped (ke = inf)."""
        return self.load.is_isometric

    @property
    def impulse_control(self) -> float:
        """Control value that adds exactly 1 to the active state in one step.

        filterexact integrates act' = (u - act)*beta exactly over a step:
        act+ = act*exp(-beta*dt) + u*(1 - exp(-beta*dt)), so
        u = 1/(1 - exp(-beta*dt)) for one step adds 1 (one stimulus, force C).
        """
        return 1.0 / -math.expm1(-self.muscle.beta * self.dt)

    def sensor_slice(self, name: str) -> slice | None:
        """Slice of ``sensordata`` for a named sensor, or None if absent."""
        sid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SENSOR, name)
        if sid < 0:
            return None
        adr = int(self.model.sensor_adr[sid])
        return slice(adr, adr + int(self.model.sensor_dim[sid]))


def check_dt(dt: float) -> float:
    """Validate a timestep in seconds (0 < dt <= 1e-3 s)."""
    dt = check_range("dt", dt, "s", low=0.0)
    if dt > 1e-3:
        raise ParameterError(
            f"dt = {dt:g} s is out of range; allowed: > 0 and <= 0.001 s "
            "(the dashpot node needs steps well below its time constants)")
    return dt


def build_spec(muscle: Muscle, load: Load, dt: float = DEFAULT_DT,
               integrator: str = "implicitfast") -> mujoco.MjSpec:
    """Load ``models/muscle.xml`` and write the parameters into it.

    Parameters
    ----------
    muscle, load : Muscle, Load
        Parameters (SI).
    dt : float
        Timestep, s.
    integrator : str
        ``"implicitfast"`` (default) or ``"implicit"``.

    Returns
    -------
    mujoco.MjSpec
        The edited spec (not compiled).
    """
    dt = check_dt(dt)
    if integrator not in INTEGRATORS:
        raise ParameterError(
            f"integrator = {integrator!r} is not supported; allowed: "
            f"{', '.join(INTEGRATORS)} (the dashpot node needs implicit tendon damping)")
    if not MUSCLE_XML.exists():
        raise FileNotFoundError(f"model file {MUSCLE_XML} not found; set RIG_MODELS_DIR "
                                "to the repository's models/ folder")
    spec = mujoco.MjSpec.from_file(str(MUSCLE_XML))
    spec.option.timestep = dt
    spec.option.integrator = INTEGRATORS[integrator]
    masses = node_masses(muscle, load, dt)

    spec.tendon("kp_parallel").stiffness[0] = muscle.kp
    spec.tendon("B_dashpot").damping[0] = muscle.B
    act = spec.actuator("active_state")
    act.dynprm[0] = 1.0 / muscle.beta  # filterexact time constant, s
    act.gainprm[0] = muscle.C           # force per unit of active state, N
    spec.body("contractile_node").mass = masses.m1

    if load.is_isometric:
        # Clamp the load: delete its slider and everything acting on it, and
        # let the series spring act on x1 alone (x2 = -x1).
        for tendon in ("ke_external", "D_external", "ki_series"):
            spec.delete(spec.tendon(tendon))
        spec.delete(spec.sensor("length_x"))
        spec.delete(spec.joint("x"))
        ki = spec.add_tendon(name="ki_series", stiffness=[muscle.ki, 0.0, 0.0],
                             springlength=[0.0, 0.0])
        ki.wrap_joint("x1", -1.0)
    else:
        spec.tendon("ki_series").stiffness[0] = muscle.ki
        spec.tendon("ke_external").stiffness[0] = load.ke
        spec.tendon("D_external").damping[0] = load.D
        spec.body("load").mass = masses.m2
    return spec


def build(muscle: Muscle, load: Load, dt: float = DEFAULT_DT,
          integrator: str = "implicitfast") -> RigModel:
    """Build and compile the rig's model (see :func:`build_spec`)."""
    spec = build_spec(muscle, load, dt, integrator)
    model = spec.compile()
    return RigModel(model=model, muscle=muscle, load=load, dt=dt, integrator=integrator,
                    masses=node_masses(muscle, load, dt))
