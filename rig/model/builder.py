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

from rig.model.compat import set_tendon_damping, set_tendon_stiffness
from rig.errors import ParameterError, check_range
from rig.model.params import Load, Muscle

#: Folder of the MJCF files: rig/models, a link to the top-level models/ that wheels
#: ship as package data (override with the environment variable RIG_MODELS_DIR).
MODELS_DIR = Path(os.environ.get("RIG_MODELS_DIR", Path(__file__).resolve().parents[1] / "models"))
#: The physics file.
MUSCLE_XML = MODELS_DIR / "muscle.xml"
#: The rendering scene (includes the physics file).
SCENE_XML = MODELS_DIR / "scene.xml"

#: Default timestep, s. Twitch error ~0.15-0.26 % of peak and phase error
#: ~0.4 deg at 50 Hz (README, "Accuracy"); both fall linearly with dt.
DEFAULT_DT = 2e-5

#: Integrators the ordinary commands (twitch, response, verify, reproduce,
#: render) accept: tendon damping is implicit, so the light dashpot node
#: (m1/B ~ 3e-8 s at the default dt) is stable.
INTEGRATORS = {
    "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
    "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
}
#: Integrators that treat tendon damping explicitly (Euler: only joint damping
#: is implicit, and the rig has none; RK4: everything explicit). They need
#: heavier nodes (see node_masses); ``rig regress`` runs them against the exact
#: discrete map (rig.discrete_map), the ordinary commands do not offer them.
EXPLICIT_DAMPING_INTEGRATORS = {
    "euler": mujoco.mjtIntegrator.mjINT_EULER,
    "rk4": mujoco.mjtIntegrator.mjINT_RK4,
}
#: Every integrator the model builder accepts (the ones rig.discrete_map covers).
ALL_INTEGRATORS = {**INTEGRATORS, **EXPLICIT_DAMPING_INTEGRATORS}

#: Omega*dt of each massless node's own mode (see node_masses).
NODE_OMEGA_DT = 1.0
#: For the explicit-damping integrators, each node also gets this many times
#: c*dt of mass (c: the damping attached to it), so that c*dt/m <= 1 (see node_masses).
NODE_DAMPING_FACTOR = 1.0


def check_integrator(integrator: str, allowed=None) -> str:
    """Validate an integrator name (lower case) against ``allowed`` (default ALL_INTEGRATORS).

    Raises
    ------
    ParameterError
        Naming the value and the allowed names.
    """
    allowed = ALL_INTEGRATORS if allowed is None else allowed
    if not isinstance(integrator, str) or integrator not in allowed:
        raise ParameterError(
            f"integrator = {integrator!r} is not supported; allowed: {', '.join(allowed)} "
            "(lower case; euler and rk4 need heavier node masses, see rig.model.builder.node_masses)")
    return integrator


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


def node_masses(muscle: Muscle, load: Load, dt: float,
                integrator: str = "implicitfast") -> NodeMasses:
    """Masses of the two nodes for a timestep and integrator.

    Implicit tendon damping (``implicitfast``, ``implicit``): each node gets
    ``m = k_node * (dt / NODE_OMEGA_DT)**2`` with ``k_node`` the sum of the
    stiffnesses attached to it (ki + kp for node 1, ki + ke for node 2), so
    its own mode sqrt(k_node/m) is at 1/dt: the lightest mass that
    semi-implicit Euler (stable for omega*dt < 2) carries with a margin of 2.
    The error of this idealisation is a ringing of amplitude ~ (velocity jump)
    * dt, so it falls with dt at first order like the integration error.

    Explicit tendon damping (``euler``, ``rk4``): the node's damping c (B for
    node 1, D for node 2) is integrated explicitly, and semi-implicit Euler on
    one node, v+ = v - (dt/m)(k q + c v), q+ = q + dt v+, is stable exactly
    when w + 2a < 4 with w = k dt^2/m and a = c dt/m (Jury test on its 2x2
    step matrix; rig.theory.discrete_stability.min_stable_node_mass), i.e.
    m > k dt^2/4 + c dt/2. The node gets ``m = k_node*(dt/NODE_OMEGA_DT)**2 +
    NODE_DAMPING_FACTOR*c*dt``, so w + a = 1: even with the coupling through
    ki doubling w, 2w + 2a = 2 stays a factor 2 inside the bound (and RK4's
    region is wider; the full maps' spectral radii are checked in
    tests/test_discrete_map.py). The load node carries max(M, m_node) in
    every case.

    Parameters
    ----------
    muscle, load : Muscle, Load
        Parameters (SI).
    dt : float
        Timestep, s.
    integrator : str
        A key of ``ALL_INTEGRATORS`` (default ``"implicitfast"``).
    """
    check_integrator(integrator)
    scale = (dt / NODE_OMEGA_DT) ** 2
    explicit = integrator in EXPLICIT_DAMPING_INTEGRATORS
    m1 = (muscle.ki + muscle.kp) * scale
    if explicit:
        m1 += NODE_DAMPING_FACTOR * muscle.B * dt
    if load.is_isometric:
        return NodeMasses(m1=m1, m2=math.nan)
    m2 = (muscle.ki + load.ke) * scale
    if explicit:
        m2 += NODE_DAMPING_FACTOR * load.D * dt
    return NodeMasses(m1=m1, m2=max(load.M, m2))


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
        Integrator name (a key of ``ALL_INTEGRATORS``).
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
        ``"implicitfast"`` (default), ``"implicit"``, or ``"euler"``/``"rk4"``
        (``ALL_INTEGRATORS``; the last two with heavier nodes, see
        :func:`node_masses`).

    Returns
    -------
    mujoco.MjSpec
        The edited spec (not compiled).
    """
    dt = check_dt(dt)
    check_integrator(integrator)
    if not MUSCLE_XML.exists():
        raise FileNotFoundError(f"model file {MUSCLE_XML} not found; set RIG_MODELS_DIR "
                                "to the repository's models/ folder")
    spec = mujoco.MjSpec.from_file(str(MUSCLE_XML))
    spec.option.timestep = dt
    spec.option.integrator = ALL_INTEGRATORS[integrator]
    masses = node_masses(muscle, load, dt, integrator)

    set_tendon_stiffness(spec.tendon("kp_parallel"), muscle.kp)
    set_tendon_damping(spec.tendon("B_dashpot"), muscle.B)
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
        ki = spec.add_tendon(name="ki_series", springlength=[0.0, 0.0])
        set_tendon_stiffness(ki, muscle.ki)
        ki.wrap_joint("x1", -1.0)
    else:
        set_tendon_stiffness(spec.tendon("ki_series"), muscle.ki)
        set_tendon_stiffness(spec.tendon("ke_external"), load.ke)
        set_tendon_damping(spec.tendon("D_external"), load.D)
        spec.body("load").mass = masses.m2
    return spec


def build(muscle: Muscle, load: Load, dt: float = DEFAULT_DT,
          integrator: str = "implicitfast") -> RigModel:
    """Build and compile the rig's model (see :func:`build_spec`)."""
    spec = build_spec(muscle, load, dt, integrator)
    model = spec.compile()
    return RigModel(model=model, muscle=muscle, load=load, dt=dt, integrator=integrator,
                    masses=node_masses(muscle, load, dt, integrator))
