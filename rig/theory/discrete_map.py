"""The exact discrete-time map of MuJoCo's update on the rig's network.

For the linear network of ``models/muscle.xml`` every integrator whose update
can be written down is a linear map of the state ``z = (q, v, a)`` (slider
positions, velocities, actuator activation) and the control u of the step:

    z_{k+1} = A z_k + b u_k,      g_k = c q_k .

This module builds (A, b, c) from the update equations of MuJoCo's source and
documentation, independently of the engine, and iterates them step by step in
float64 (:func:`run_map`: the reference that ``rig regress`` holds the engine
to) or by block doubling (:func:`map_twitch_fast`: the same map, vectorised,
for predicted errors).

The network (Eqs. 1-2 with node masses; rig.theory.closed_form.network_tf)
-------------------------------------------------------------------
q = (x1, x) (isometric: q = (x1,), the load's slider is deleted), and

    Mass q'' = -K q - D q' + b_a a,     a' = beta (u - a)  (filter / filterexact)

with Mass = diag(m1, m2), K = [[ki + kp, -ki], [-ki, ki + ke]] (isometric:
ki + kp), D = diag(B, D) (isometric: B) and b_a = (-C, 0): the actuator's gear
-1 makes its force C*a a tension on x1. Transducer force g = -ke x (Eq. 6);
isometric g = ki x2 = -ki x1. Muscle force f = ki (x - x1) (Eq. 20).

MuJoCo's update (mj_step: mj_forward, then the integrator)
----------------------------------------------------------
mj_forward evaluates the sensors at z_k (so the rig's row k is q_k: the
logging convention) and the smooth force f_k = -K q_k - D v_k + b_a a_k (tendon
springs and dampers in qfrc_passive, the actuator in qfrc_actuator; the force
uses a_k, not a_{k+1}: ``actearly`` is off). Then, with h = dt:

* ``implicitfast`` and ``implicit`` (mj_implicitSkip): qDeriv = -D, because
  mjd_passive_vel adds every tendon damping as J^T B J, the actuator has no
  velocity-dependent gain or bias (mjd_actuator_vel adds 0), and the RNE
  derivative of ``implicit`` is 0 (sliders on the world body, no gravity).
  So (Mass + h D) (v_{k+1} - v_k) = h f_k, q_{k+1} = q_k + h v_{k+1}
  (documentation, "Numerical integration", Eq. eq_implicit_update). The two
  differ only in the factorisation (L^T L vs LU): equal maps, round-off apart.
* ``euler`` (mj_EulerSkip): its implicit part holds joint damping only
  (dof_damping, 0 here); tendon damping stays in f_k, explicit:
  Mass (v_{k+1} - v_k) = h f_k, q_{k+1} = q_k + h v_{k+1} (semi-implicit Euler).
* activation, every single-step integrator (mj_advance -> mj_nextActivation):
  filterexact: a_{k+1} = a_k + (u_k - a_k)(1 - e^{-beta h});
  filter:      a_{k+1} = a_k + h beta (u_k - a_k).
* ``rk4`` (mj_RungeKutta, tableau A = [[1/2], [0, 1/2], [0, 0, 1]],
  B = (1/6, 1/3, 1/3, 1/6), ctrl held over the step): four stages of
  z' = F z + G u, the continuous dynamics with tendon damping explicit, whose
  B-weighted slope is K = T(hF) (F z_k + G u_k), T(Y) = I + Y/2 + Y^2/6 + Y^3/24.
  mj_advance then applies it: v += h K_v, q += h K_q, and the activation goes
  through mj_nextActivation with act_dot = K_a, i.e. a += h K_a for filter
  but a += tau (1 - e^{-h/tau}) K_a for filterexact (tau = 1/beta). The
  filterexact step of RK4 is therefore neither exact nor fourth order: a twitch
  decays per step by 1 - (1 - e^{-z})(1 - z/2 + z^2/6 - z^3/24), z = beta h,
  i.e. at the rate beta (1 - z/2 + O(z^2)): first order. The map copies it.

Stimulus convention (rig.engines.mujoco, rig.model.builder.RigModel.impulse_control): the
initial activation is the number of stimuli on step 0, the control of step k
is (stimuli of step k+1) * 1/(1 - e^{-beta h}), which adds exactly 1 per
stimulus to a_{k+1} under filterexact (under filter it adds
beta h/(1 - e^{-beta h}) = 1 + beta h/2 + ...; under RK4 + filterexact
(1 - z/2 + z^2/6 - z^3/24) per stimulus, and also moves q, v within the step).

Not covered: MuJoCo 4's ``discrete`` integrator. Its step on this network is
not linear in the state (superposition fails by 5e-4 relative in the
isometric case and by 4e-2 to 9e-2 with an elastic load at dt = 1e-4 s on
MuJoCo 4.0.1, measured with ``scripts/integrator_findings.py``), so no linear
map of it exists to check it against; nor does it follow its documented
update (M + h D + h^2 K) dv = h (f - h K v), and on the stiff fast muscle
(ke = 3000 g/mm, 20 g) its twitch is 8.6 % off Eq. (7) at dt = 1e-4 s where
implicitfast is 1.1 % off.

Examples
--------
>>> from rig.model.params import Load, preset
>>> dmap = step_matrices(preset("plantaris"), Load.isometric(), 2e-5, "implicitfast")
>>> dmap.A.shape, bool(dmap.spectral_radius < 1)
((3, 3), True)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from rig.errors import ParameterError, check_range
from rig.model.params import Load, Muscle

#: Integrators whose update on this network is written down here.
MAPPED_INTEGRATORS = ("implicitfast", "implicit", "euler", "rk4")
#: Actuator dynamics covered: MuJoCo's dyntype names.
DYNTYPES = ("filterexact", "filter")


# --------------------------------------------------------------------------- network

@dataclass(frozen=True, eq=False)
class Network:
    """Continuous-time matrices of the rig's network with node masses (SI).

    ``mass q'' = -stiffness q - damping q' + actuator a``, ``g = transducer q``,
    ``f = muscle_force q``; q = (x1, x) in m, or (x1,) when isometric.

    Attributes
    ----------
    mass, stiffness, damping : numpy.ndarray
        (n, n) in kg, N/m, N*s/m.
    actuator : numpy.ndarray
        (n,) generalised force per unit activation, N.
    transducer, muscle_force : numpy.ndarray
        (n,) output rows, N/m.
    beta : float
        Active-state rate, 1/s.
    C : float
        Active-state force per unit activation, N.
    """

    mass: np.ndarray
    stiffness: np.ndarray
    damping: np.ndarray
    actuator: np.ndarray
    transducer: np.ndarray
    muscle_force: np.ndarray
    beta: float
    C: float

    @property
    def n_dof(self) -> int:
        """Number of sliders (2, or 1 when isometric)."""
        return self.mass.shape[0]


def network(muscle: Muscle, load: Load, masses: tuple[float, float]) -> Network:
    """The network's matrices for node masses ``(m1, m2)`` in kg (m2 unused if isometric)."""
    m1 = check_range("m1", masses[0], "kg", low=0.0)
    ki, kp, B, C = muscle.ki, muscle.kp, muscle.B, muscle.C
    if load.is_isometric:
        return Network(mass=np.array([[m1]]), stiffness=np.array([[ki + kp]]),
                       damping=np.array([[B]]), actuator=np.array([-C]),
                       transducer=np.array([-ki]), muscle_force=np.array([-ki]),
                       beta=muscle.beta, C=C)
    m2 = check_range("m2", masses[1], "kg", low=0.0)
    return Network(mass=np.diag([m1, m2]),
                   stiffness=np.array([[ki + kp, -ki], [-ki, ki + load.ke]]),
                   damping=np.diag([B, load.D]), actuator=np.array([-C, 0.0]),
                   transducer=np.array([0.0, -load.ke]), muscle_force=np.array([-ki, ki]),
                   beta=muscle.beta, C=C)


# --------------------------------------------------------------------------- the map

@dataclass(frozen=True, eq=False)
class DiscreteMap:
    """One step of an integrator as a linear map: z+ = A z + b u (see the module docstring).

    Attributes
    ----------
    A : numpy.ndarray
        (2n+1, 2n+1) step matrix on z = (q [m], v [m/s], a [activation]).
    b : numpy.ndarray
        (2n+1,) response of z+ to the control u of the step.
    network : Network
        The network it integrates.
    dt : float
        Timestep, s.
    integrator, dyntype : str
        What it copies.
    impulse_control : float
        Control that the rig applies per stimulus, 1/(1 - e^{-beta dt}).
    """

    A: np.ndarray
    b: np.ndarray
    network: Network
    dt: float
    integrator: str
    dyntype: str
    impulse_control: float

    @property
    def spectral_radius(self) -> float:
        """max |eigenvalue of A|: the map is stable when < 1."""
        return float(np.max(np.abs(np.linalg.eigvals(self.A))))

    def initial_state(self, stimuli_on_step0: float = 1.0) -> np.ndarray:
        """z_0: at rest, activation = the stimuli of step 0 (rig.engines.mujoco's convention)."""
        z = np.zeros(self.A.shape[0])
        z[-1] = stimuli_on_step0
        return z


def impulse_control(muscle: Muscle, dt: float) -> float:
    """The rig's control per stimulus, 1/(1 - e^{-beta dt}) (rig.model.builder.RigModel.impulse_control)."""
    return 1.0 / -math.expm1(-muscle.beta * dt)


def _check(integrator: str, dyntype: str) -> None:
    if integrator not in MAPPED_INTEGRATORS:
        raise ParameterError(f"integrator = {integrator!r} has no exact map here; allowed: "
                             f"{', '.join(MAPPED_INTEGRATORS)}")
    if dyntype not in DYNTYPES:
        raise ParameterError(f"dyntype = {dyntype!r} is not covered; allowed: "
                             f"{', '.join(DYNTYPES)}")


def step_matrices(muscle: Muscle, load: Load, dt: float, integrator: str,
                  masses: tuple[float, float] | None = None,
                  dyntype: str = "filterexact") -> DiscreteMap:
    """Build the step map of ``integrator`` on the rig's network.

    Parameters
    ----------
    muscle, load : Muscle, Load
        Parameters (SI).
    dt : float
        Timestep, s.
    integrator : {"implicitfast", "implicit", "euler", "rk4"}
        MuJoCo's integrator.
    masses : (float, float), optional
        Node masses (m1, m2), kg; default rig.model.builder.node_masses for this
        integrator (m2 is ignored when isometric).
    dyntype : {"filterexact", "filter"}
        The actuator's activation dynamics (the rig's model uses filterexact).

    Returns
    -------
    DiscreteMap
    """
    _check(integrator, dyntype)
    h = check_range("dt", dt, "s", low=0.0)
    if masses is None:
        from rig.model.builder import node_masses  # local: rig.model builds MuJoCo models
        nm = node_masses(muscle, load, h, integrator)
        masses = (nm.m1, 0.0 if load.is_isometric else nm.m2)
    net = network(muscle, load, masses)
    n = net.n_dof
    N = 2 * n + 1
    beta = net.beta
    one_minus_e = -math.expm1(-beta * h)          # 1 - e^{-beta h}
    # force rows on z: f = -K q - D v + b_a a
    force = np.hstack([-net.stiffness, -net.damping, net.actuator[:, None]])
    if integrator in ("implicitfast", "implicit", "euler"):
        metric = net.mass + h * net.damping if integrator != "euler" else net.mass
        dv = h * np.linalg.solve(metric, force)                 # v+ - v, on z
        A = np.zeros((N, N))
        A[n:2 * n] = dv
        A[n:2 * n, n:2 * n] += np.eye(n)                       # v+ = v + dv
        A[:n] = h * A[n:2 * n]
        A[:n, :n] += np.eye(n)                                 # q+ = q + h v+
        b = np.zeros(N)
        if dyntype == "filterexact":
            A[-1, -1], b[-1] = 1.0 - one_minus_e, one_minus_e
        else:
            A[-1, -1], b[-1] = 1.0 - h * beta, h * beta
        return DiscreteMap(A=A, b=b, network=net, dt=h, integrator=integrator,
                           dyntype=dyntype, impulse_control=impulse_control(muscle, h))
    # rk4: z' = F z + G u with everything explicit
    F = np.zeros((N, N))
    F[:n, n:2 * n] = np.eye(n)
    F[n:2 * n] = np.linalg.solve(net.mass, force)
    F[-1, -1] = -beta
    G = np.zeros(N)
    G[-1] = beta
    Y = h * F
    T = np.eye(N) + Y / 2.0 + Y @ Y / 6.0 + Y @ Y @ Y / 24.0   # B-weighted stage sum
    S = np.eye(N)
    if dyntype == "filterexact":
        S[-1, -1] = one_minus_e / (beta * h)    # mj_nextActivation: tau(1-e^{-h/tau}) instead of h
    A = np.eye(N) + h * S @ T @ F
    b = h * S @ T @ G
    return DiscreteMap(A=A, b=b, network=net, dt=h, integrator=integrator, dyntype=dyntype,
                       impulse_control=impulse_control(muscle, h))


# --------------------------------------------------------------------------- iteration

@dataclass(frozen=True, eq=False)
class MapRecording:
    """The map's logged signals, row k = state at t_k before that step's motion.

    Attributes
    ----------
    time_s : numpy.ndarray
        t_k = k dt, s.
    g_N, f_N : numpy.ndarray
        Transducer force (Eq. 6; isometric ki x2) and muscle force ki x2, N.
    x_m, x1_m : numpy.ndarray
        Muscle length change x (0 when isometric) and x1, m.
    active_N : numpy.ndarray
        Actuator force C a, N.
    """

    time_s: np.ndarray
    g_N: np.ndarray
    f_N: np.ndarray
    x_m: np.ndarray
    x1_m: np.ndarray
    active_N: np.ndarray


def run_map(dmap: DiscreteMap, counts) -> MapRecording:
    """Iterate the map step by step over a stimulus-count sequence (the reference).

    Parameters
    ----------
    dmap : DiscreteMap
        The step map.
    counts : array of int
        Stimuli per step (rig.model.stimulus.StimulusTrain.counts): a_0 = counts[0],
        and the control of step k is counts[k+1] * dmap.impulse_control.

    Returns
    -------
    MapRecording
        Non-finite values where the map diverges (no exception).
    """
    return run_maps([dmap], counts)[0]


def run_maps(dmaps, counts) -> list[MapRecording]:
    """:func:`run_map` for several maps of one state size, stepped side by side.

    The same step-by-step float64 iteration, z_{k+1} = A z_k + b u_k, on a
    stack of states (one matrix-vector product per map and step, done as
    one batched product), so that a regression matrix costs one Python loop
    per timestep instead of one per cell.
    """
    dmaps = list(dmaps)
    counts = np.asarray(counts, dtype=float)
    if counts.ndim != 1 or counts.size == 0:
        raise ParameterError("counts must be a non-empty 1-D array of stimuli per step")
    if not dmaps or len({d.A.shape for d in dmaps}) != 1:
        raise ParameterError("run_maps needs one or more maps of the same state size")
    nsteps = counts.size
    nxt = np.zeros(nsteps)
    nxt[:-1] = counts[1:]                  # the control of step k adds the stimuli of step k+1
    A = np.stack([d.A for d in dmaps])
    bu = np.stack([d.b * d.impulse_control for d in dmaps])    # z response per stimulus
    Z = np.empty((nsteps,) + bu.shape)
    z = np.stack([d.initial_state(counts[0]) for d in dmaps])
    with np.errstate(over="ignore", invalid="ignore"):
        for k in range(nsteps):
            Z[k] = z
            z = (A @ z[:, :, None])[:, :, 0]
            if nxt[k]:
                z = z + bu * nxt[k]
    return [_recording(d, Z[:, i]) for i, d in enumerate(dmaps)]


def _recording(dmap: DiscreteMap, Z: np.ndarray) -> MapRecording:
    net, n = dmap.network, dmap.network.n_dof
    q = Z[:, :n]
    with np.errstate(over="ignore", invalid="ignore"):
        g, f = q @ net.transducer, q @ net.muscle_force
    x = q[:, 1] if n == 2 else np.zeros(Z.shape[0])
    return MapRecording(time_s=np.arange(Z.shape[0]) * dmap.dt, g_N=g, f_N=f, x_m=x,
                        x1_m=q[:, 0].copy(), active_N=net.C * Z[:, -1])


def discrete_twitch(muscle: Muscle, load: Load, dt: float, integrator: str, n_steps: int,
                    masses: tuple[float, float] | None = None,
                    dyntype: str = "filterexact") -> np.ndarray:
    """Transducer force of a twitch (one stimulus at t = 0) per logged step, N.

    The step-by-step reference (:func:`run_map`); see :func:`step_matrices`
    for the parameters. ``n_steps`` rows: g at t_0 ... t_{n-1}.
    """
    if isinstance(n_steps, bool) or int(n_steps) != n_steps or n_steps < 1:
        raise ParameterError(f"n_steps = {n_steps!r} is out of range; allowed: an integer >= 1")
    counts = np.zeros(int(n_steps))
    counts[0] = 1.0
    return run_map(step_matrices(muscle, load, dt, integrator, masses, dyntype), counts).g_N


def power_sequence(A: np.ndarray, z0: np.ndarray, n_steps: int) -> np.ndarray:
    """z_k = A^k z0 for k < n_steps, as an (n_steps, N) array, by block doubling.

    [z_0 .. z_{m-1}] -> [z_0 .. z_{2m-1}] with A^m, then A^m -> A^{2m}:
    log2(n_steps) matrix products instead of n_steps matrix-vector ones. Agrees
    with step-by-step iteration to ~1e-13 of the peak on the rig's maps
    (tests/test_discrete_map.py).
    """
    n_steps = int(n_steps)
    Z = np.empty((n_steps, np.size(z0)))
    Z[0] = z0
    P = np.asarray(A, dtype=float)
    m = 1
    with np.errstate(over="ignore", invalid="ignore"):
        while m < n_steps:
            k = min(m, n_steps - m)
            np.matmul(Z[:k], P.T, out=Z[m:m + k])     # z_{m+j} = A^m z_j
            P = P @ P
            m += k
    return Z


def map_twitch_fast(dmap: DiscreteMap, n_steps: int) -> np.ndarray:
    """Transducer force of a twitch under ``dmap``, N, vectorised (:func:`power_sequence`)."""
    return _recording(dmap, power_sequence(dmap.A, dmap.initial_state(1.0), n_steps)).g_N


def network_twitch(net: Network, dt: float, n_steps: int) -> np.ndarray:
    """Continuous-time twitch of the same network (node masses included) at k dt, N.

    The exact solution z(t) = expm(F t) z_0 of Mass q'' = -K q - D q' + b_a a,
    a' = -beta a, a(0) = 1, in the physical coordinates (q, v, a), advanced by
    expm(F dt) in doubling blocks. It is the continuous counterpart of the map
    (the integration error alone is map minus this). The same function as
    rig.theory.closed_form.twitch(..., node_masses=...), whose companion-form
    realisation loses ~1e-7 of the peak at dt = 1e-5 s where this one keeps
    ~1e-10 (against a 50-digit reference, see tests/test_discrete_map.py).
    """
    n = net.n_dof
    N = 2 * n + 1
    F = np.zeros((N, N))
    F[:n, n:2 * n] = np.eye(n)
    F[n:2 * n] = np.linalg.solve(net.mass, np.hstack([-net.stiffness, -net.damping,
                                                       net.actuator[:, None]]))
    F[-1, -1] = -net.beta
    z0 = np.zeros(N)
    z0[-1] = 1.0
    return power_sequence(scipy.linalg.expm(F * dt), z0, n_steps)[:, :n] @ net.transducer
