"""Build the MuJoCo model of the rig from a Muscle and a Load.

There is one physics file, ``models/muscle.xml``; this module loads it as an
``MjSpec``, writes the parameter values into its named elements, chooses the
node masses (see :func:`node_masses`) and compiles it. The isometric condition
(ke -> inf) clamps the load: its slider is deleted, so x = 0 exactly and the
series spring acts on x1 alone.

The nonlinear variants (:class:`rig.model.nonlinearity.Nonlinearity`) are
written in the same way, into the same elements, only when switched on
(:func:`apply_nonlinearity`): with every variant off the spec, the compiled
model and every trace are today's, bit for bit.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from rig.model import units
from rig.model.compat import set_tendon_damping, set_tendon_stiffness
from rig.errors import ParameterError, check_range
from rig.model.nonlinearity import LINEAR, Nonlinearity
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
                integrator: str = "implicitfast", *,
                series_stiffness: float | None = None) -> NodeMasses:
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
    series_stiffness : float, optional
        Stiffness of the series spring in node 2's rule, N/m (default ki).
        A stiffening series spring (``--ki2``/``--ki3``) passes its largest
        tangent stiffness, so that the undamped load node, whose springs are
        explicit, keeps omega*dt <= 1 there (see rig.engines.base.build_condition).
    """
    check_integrator(integrator)
    scale = (dt / NODE_OMEGA_DT) ** 2
    explicit = integrator in EXPLICIT_DAMPING_INTEGRATORS
    m1 = (muscle.ki + muscle.kp) * scale
    if explicit:
        m1 += NODE_DAMPING_FACTOR * muscle.B * dt
    if load.is_isometric:
        return NodeMasses(m1=m1, m2=math.nan)
    ks = muscle.ki if series_stiffness is None else max(muscle.ki, float(series_stiffness))
    m2 = (ks + load.ke) * scale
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
    nonlinearity : Nonlinearity
        The variants built in (default: none, the linear model).
    """

    model: mujoco.MjModel
    muscle: Muscle
    load: Load
    dt: float
    integrator: str
    masses: NodeMasses
    nonlinearity: Nonlinearity = LINEAR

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

    def initial_activation(self, n_stimuli: int) -> float:
        """Active state at t = 0 holding ``n_stimuli`` stimuli of step 0, impulses.

        MuJoCo clamps ``act`` to ``actrange`` only after a step, and uses a value
        set by hand as it is; so the rig clamps it here (``--act-max``).
        """
        a = float(n_stimuli)
        return a if a <= self.nonlinearity.act_max else float(self.nonlinearity.act_max)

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
               integrator: str = "implicitfast",
               nonlinearity: Nonlinearity | None = None, *,
               series_stiffness: float | None = None) -> mujoco.MjSpec:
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
    nonlinearity : Nonlinearity, optional
        Variants to build in (:func:`apply_nonlinearity`); None or all off:
        the linear model.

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
    masses = node_masses(muscle, load, dt, integrator, series_stiffness=series_stiffness)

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
    if nonlinearity is not None and not nonlinearity.is_linear:
        apply_nonlinearity(spec, muscle, load, nonlinearity, dt)
    return spec


def build(muscle: Muscle, load: Load, dt: float = DEFAULT_DT,
          integrator: str = "implicitfast",
          nonlinearity: Nonlinearity | None = None, *,
          series_stiffness: float | None = None) -> RigModel:
    """Build and compile the rig's model (see :func:`build_spec`; ``series_stiffness``:
    :func:`node_masses`)."""
    if (nonlinearity is None or nonlinearity.is_linear) and series_stiffness is None:
        spec = build_spec(muscle, load, dt, integrator)     # the linear model, as ever
    else:
        spec = build_spec(muscle, load, dt, integrator, nonlinearity,
                          series_stiffness=series_stiffness)
    model = spec.compile()
    return RigModel(model=model, muscle=muscle, load=load, dt=dt, integrator=integrator,
                    masses=node_masses(muscle, load, dt, integrator,
                                       series_stiffness=series_stiffness),
                    nonlinearity=LINEAR if nonlinearity is None else nonlinearity)


# --------------------------------------------------------------------------- variants

#: Friction's soft constraint: time constant in steps (MuJoCo's floor is 2 dt,
#: "refsafe"), damping ratio 1, and an impedance near 1. Under a load below the
#: friction the load creeps at v = F/c with c = imp/(1-imp) * m * 2/(dmax*tc)
#: (docs/nonlinear-variants.md): 1e4 * m/dt here, 1e6 times MuJoCo's defaults
#: (solref 0.02 1, solimp 0.9 0.95), which creep 0.26 mm/s per g at 40 g.
FRICTION_TIMECONST_STEPS = 2.0
FRICTION_SOLIMP = (0.9999, 0.9999, 0.001, 0.5, 2.0)
#: Upper end of the force range that keeps the force-velocity actuator from pushing, N.
FV_FORCE_MAX_N = 1e10


def friction_solref(dt: float) -> list[float]:
    """``solref_friction`` of the load slider at timestep dt: [tc = 2 dt s, damping ratio 1]."""
    return [FRICTION_TIMECONST_STEPS * dt, 1.0]


def apply_nonlinearity(spec: mujoco.MjSpec, muscle: Muscle, load: Load,
                       nonlinearity: Nonlinearity, dt: float) -> None:
    """Write the active variants into a spec of the rig (see rig.model.nonlinearity).

    Only the variants switched on touch the spec. The tendon polynomials are
    ``stiffness``/``damping`` = [linear, quadratic, cubic] (MuJoCo >= 3.7.0);
    force-velocity is an affine gain [C, 0, -C/vmax] on the actuator's velocity
    (gear -1: the shortening speed u = -x1') with ``forcerange`` [0, ...] so
    the muscle never pushes; saturation is ``actrange`` [0, N]; friction is the
    load slider's ``frictionloss`` with :func:`friction_solref` and
    :data:`FRICTION_SOLIMP`.

    Raises
    ------
    ParameterError
        Friction without a moving load mass, or polynomials on MuJoCo < 3.7.0.
    """
    nl = nonlinearity
    nl.check_load(load)
    nl.check_mujoco(mujoco.__version__)
    for tendon, attr, lin, b, c in (("ki_series", "stiffness", muscle.ki, nl.ki2, nl.ki3),
                                    ("kp_parallel", "stiffness", muscle.kp, nl.kp2, nl.kp3),
                                    ("B_dashpot", "damping", muscle.B, nl.B2, nl.B3)):
        if b != 0.0 or c != 0.0:
            coef = getattr(spec.tendon(tendon), attr)
            if np.ndim(coef) == 0 or np.size(coef) < 3:
                raise ParameterError(f"{nl.names(nl.polynomial)}: this MuJoCo "
                                     f"({mujoco.__version__}) has no polynomial tendon {attr}; "
                                     "allowed: MuJoCo >= 3.7.0", arguments=nl.polynomial)
            coef[0], coef[1], coef[2] = lin, b, c
    act = spec.actuator("active_state")
    if math.isfinite(nl.fv_vmax):
        act.gaintype = mujoco.mjtGain.mjGAIN_AFFINE
        act.gainprm[2] = -muscle.C / nl.fv_vmax    # gain = C - (C/vmax) * u, N per impulse
        act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.forcerange = [0.0, FV_FORCE_MAX_N]
    if math.isfinite(nl.act_max):
        act.actlimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.actrange = [0.0, nl.act_max]
    if nl.friction > 0.0:
        joint = spec.joint("x")
        joint.frictionloss = nl.friction
        joint.solref_friction = friction_solref(dt)
        joint.solimp_friction = list(FRICTION_SOLIMP)


def friction_creep(nonlinearity: Nonlinearity, muscle: Muscle, load: Load,
                   dt: float = DEFAULT_DT, *, probe_steps: int = 200) -> dict | None:
    """How fast a load held by friction still creeps, predicted and measured.

    MuJoCo's friction is a soft constraint: below the friction force the load
    moves as if through a damper c = D*B, D = imp/((1-imp)/m), B = 2/(dmax*tc)
    (``mj_makeImpedance``; tc the time constant). The probe measures it: one
    slider of the load node's mass, the same friction, solref and solimp,
    pushed by half the friction force for ``probe_steps`` steps.

    Returns
    -------
    dict or None
        None without friction; else ``load_mass_g``, ``friction_g``,
        ``stick_viscosity_N_s_per_m`` (c), ``creep_mm_per_s_per_g`` (1/c in
        mm/s per g of sub-threshold force, predicted), ``measured_creep_mm_per_s_per_g``,
        ``solref_friction`` and ``solimp_friction``.
    """
    if nonlinearity.friction == 0.0:
        return None
    nonlinearity.check_load(load)
    m = node_masses(muscle, load, dt).m2
    solref = friction_solref(dt)
    imp, dmax = FRICTION_SOLIMP[0], FRICTION_SOLIMP[1]
    tc = max(solref[0], 2.0 * dt)                      # MuJoCo's refsafe floor
    c = imp / (1.0 - imp) * m * 2.0 / (dmax * tc)
    spec = mujoco.MjSpec()
    spec.option.timestep = dt
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.gravity = [0.0, 0.0, 0.0]
    body = spec.worldbody.add_body(name="load", mass=m, inertia=[1e-12] * 3)
    body.add_joint(name="x", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[1.0, 0.0, 0.0],
                   frictionloss=nonlinearity.friction, solref_friction=solref,
                   solimp_friction=list(FRICTION_SOLIMP))
    model = spec.compile()
    data = mujoco.MjData(model)
    push = 0.5 * nonlinearity.friction
    data.qfrc_applied[0] = push
    for _ in range(probe_steps):
        mujoco.mj_step(model, data)
    per_g = 1e3 * units.GRAM_FORCE_N                   # (m/s per N) -> (mm/s per g)
    return {"load_mass_g": units.mass_from_si(load.M), "node_mass_kg": m,
            "friction_g": units.force_from_si(nonlinearity.friction),
            "stick_viscosity_N_s_per_m": c, "creep_mm_per_s_per_g": per_g / c,
            "measured_creep_mm_per_s_per_g": per_g * float(data.qvel[0]) / push,
            "solref_friction": solref, "solimp_friction": list(FRICTION_SOLIMP)}
