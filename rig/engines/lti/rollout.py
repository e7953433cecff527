"""The ``lti`` engine: MuJoCo's implicit update of the rig's network, run as a linear map.

For the rig's linear network, one MuJoCo step with the ``implicitfast`` or
``implicit`` integrator is an exact linear map of the state. This module
writes that map down from MuJoCo's update equations and runs it in a
numerically sound block-modal form (:mod:`rig.engines.lti.modal`), driven by the
sparse stimulus counts, with exact block averaging. It is a verified shortcut
for this linear model (held to the MuJoCo engine at round-off by
tests/test_lti.py), never a replacement for the physics engine.

The per-step map
----------------
State s = (q, v, a): joint positions q = (x1, x) (q = x1 when isometric: the
load's slider is deleted), their velocities v, and the actuator activation a
(active state in impulses). MuJoCo's step (``mj_implicitSkip`` then
``mj_advance``, MuJoCo >= 3) on this model, with node masses M = diag(m1, m2)
(:func:`rig.model.builder.node_masses`), stiffness K, tendon damping Dv = diag(B, D)
and actuator force -C a on x1 (gear -1, gain C, force = C*act):

    f(q, v, a) = -K q - Dv v + b a,              b = (-C, 0)
    (M + dt Dv) dv = dt f(q, v, a)               (qH = M - dt qDeriv, qDeriv = -Dv)
    v+ = v + dv,     q+ = q + dt v+              (semi-implicit position update)
    a+ = a + (u - a)(1 - exp(-dt/tau)),          tau = 1/beta  (filterexact)

The springs are explicit (evaluated at q), the dampers implicit. Elastic:
K = [[ki + kp, -ki], [-ki, ki + ke]]; isometric: K = ki + kp, Dv = B.
``implicit`` adds the Coriolis and actuator-velocity derivatives to qDeriv,
which are zero here, so both integrators give the same map. ``euler``
(``mj_EulerSkip``; the rig has no joint damping, so nothing is implicit)
solves M dv = dt f instead, and ``rk4`` (``mj_RungeKutta``) takes the classic
four explicit stages, its activation advanced by filterexact from the mean
slope (:func:`_rk4_map`); both with their heavier nodes.

Stimulus and logging conventions (:mod:`rig.model.stimulus`, :mod:`rig.engines.mujoco`):
the control of step k is u_k = c[k+1] / (1 - exp(-beta dt)) (the stimuli of
step k+1), so a+ = e a + w c[k+1] with e = exp(-dt/tau) and w = (1 - e) /
(1 - exp(-beta dt)) = 1 to within eps/(beta dt) (:func:`stimulus_increment`),
and a(0) = c[0] exactly (the initial activation). With E = Phi - I,

    s[k+1] = (I + E) s[k] + gamma c[k+1],   s[0] = (0, .., 0, c[0]),

gamma = (0, .., 0, w) (for rk4 the control also reaches q and v within its
step, :func:`step_matrices`), and row k of the log is y[k] = H s[k] =
(x1, x, C a) at t_k, before the motion of step k. With ``average_steps`` = B
the log holds the means over the steps [bB, (b+1)B) of every full block, as
the MuJoCo engine logs them; the transducer force is g = -ke x (Eq. 6;
ki (x - x1) when isometric) and the muscle force f = ki (x - x1) (Eq. 20), as
in :func:`rig.engines.mujoco.simulate`.

Numerical form: :mod:`rig.engines.lti.modal` and :mod:`rig.engines.lti.blocks` (block-modal,
delta form, modes refined with exact residuals, a two-level recursion over
strides of >= 64 steps that exploits the sparse stimuli). Measured against
the MuJoCo engine (MuJoCo 4.0.1, tests/test_lti.py): <= ~5e-14 of the peak
for dt 1e-3 .. 1e-5 s, about the distance between MuJoCo and the exact map
itself.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

from rig.errors import DivergenceError, ParameterError
from rig.engines.lti.blocks import block_means
from rig.engines.lti.modal import ModalForm, modal_form
from rig.model.builder import check_dt, node_masses
from rig.model.params import Load, Muscle
from rig.io.recording import Recording
from rig.model.stimulus import stimulus_counts
from rig.engines.base import DIVERGENCE_LIMIT_M, check_variants, recording_from_logs

#: Integrators whose update this engine reproduces: implicitfast and implicit give
#: the same map here; euler and rk4 integrate the tendon dampers explicitly (with
#: their heavier nodes, rig.model.node_masses).
LTI_INTEGRATORS = ("implicitfast", "implicit", "euler", "rk4")
#: MuJoCo's mjMAXVAL: a |qacc| beyond it is flagged as a bad acceleration.
MUJOCO_MAX_VALUE = 1e10
#: Output blocks per chunk: bounds memory (~16 bytes x states x chunk per array).
CHUNK_BLOCKS = 65536

ProgressFn = Callable[[int, int], None]


def step_matrices(muscle: Muscle, load: Load, dt: float,
                  integrator: str = "implicitfast") -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The per-step map of MuJoCo's update on the rig's network, as Phi - I.

    Parameters
    ----------
    muscle, load : Muscle, Load
        Parameters (SI).
    dt : float
        Timestep, s.
    integrator : {"implicitfast", "implicit", "euler", "rk4"}
        The MuJoCo integrator copied (the first two give the same map here).

    Returns
    -------
    E : (n, n) array
        Phi - I, state (q, v, a): n = 5 (elastic, inertial) or 3 (isometric),
        computed without forming I + E (the small increments keep their digits).
    gamma : (n,) array
        State added at step k >= 1 by one stimulus of step k (its control
        acts in step k-1). A stimulus of step 0 is the initial state a = 1.
    H : (3, n) array
        Outputs (x1 in m, x in m, active force C*a in N); the x row is zero
        when isometric.
    """
    dt = check_dt(dt)
    _check_integrator(integrator)
    nm = node_masses(muscle, load, dt, integrator)
    if load.is_isometric:
        mass = np.array([nm.m1])
        K = np.array([[muscle.ki + muscle.kp]])
        damp = np.array([muscle.B])
        b = np.array([-muscle.C])
    else:
        mass = np.array([nm.m1, nm.m2])
        K = np.array([[muscle.ki + muscle.kp, -muscle.ki], [-muscle.ki, muscle.ki + load.ke]])
        damp = np.array([muscle.B, load.D])
        b = np.array([-muscle.C, 0.0])
    n = mass.size
    N = 2 * n + 1
    e = _decay(muscle, dt)
    u_one = 1.0 / -math.expm1(-muscle.beta * dt)   # the rig's control of one stimulus
    if integrator == "rk4":
        E, gamma = _rk4_map(mass, K, damp, b, muscle.beta, dt, e)
        gamma = gamma * u_one
    else:
        E = _semi_implicit_map(mass, K, damp, b, dt, explicit=integrator == "euler")
        # filterexact: a+ - a = -(1 - e) a + (1 - e) u with MuJoCo's e = exp(-dt/tau),
        # tau = 1/beta as stored; fl(e) - 1 is exact (Sterbenz), the decay MuJoCo applies.
        E[-1, -1] = e - 1.0
        gamma = np.zeros(N)
        gamma[-1] = (1.0 - e) * u_one              # stimulus_increment
    H = np.zeros((3, N))
    H[0, 0] = 1.0
    if n == 2:
        H[1, 1] = 1.0
    H[2, -1] = muscle.C
    return E, gamma, H


def _semi_implicit_map(mass, K, damp, b, dt: float, *, explicit: bool) -> np.ndarray:
    """E = Phi - I of implicitfast/implicit ((M + dt Dv) dv = dt f) or euler (M dv = dt f)."""
    n = mass.size
    if explicit:
        inv = 1.0 / mass
        keep_v = (mass - dt * damp) * inv           # 1 + dv_v = 1 - dt Dv / M
    else:
        inv = 1.0 / (mass + dt * damp)
        keep_v = mass * inv                         # 1 + dv_v = M / (M + dt Dv)
    dv_q = -dt * inv[:, None] * K                   # dv = dv_q q + dv_v v + dv_a a
    dv_a = dt * inv * b
    E = np.zeros((2 * n + 1, 2 * n + 1))
    E[:n, :n] = dt * dv_q                           # q+ - q = dt (v + dv)
    E[:n, n:2 * n] = dt * np.diag(keep_v)
    E[:n, -1] = dt * dv_a
    E[n:2 * n, :n] = dv_q                           # v+ - v = dv
    E[n:2 * n, n:2 * n] = np.diag(-dt * damp * inv)
    E[n:2 * n, -1] = dv_a
    return E


def _rk4_map(mass, K, damp, b, beta: float, dt: float, e: float):
    """E = Phi - I and the control's column of MuJoCo's RK4 step (``mj_RungeKutta``).

    Classic RK4 on x' = A x + c u (q' = v, M v' = -K q - Dv v + b a, a' = (u - a)/tau,
    every force explicit): stage slopes K_j = K_0 + c_j dt A K_(j-1) with
    K_0 = [A | c], c_j = (1/2, 1/2, 1); q and v advance by dt * (K_0 + 2 K_1 + 2 K_2 +
    K_3)/6, the activation by that mean slope times tau (1 - e) (filterexact in
    ``mj_advance``), which is why RK4's activation step is not exact.
    """
    n = mass.size
    N = 2 * n + 1
    tau = 1.0 / beta
    A = np.zeros((N, N))
    A[:n, n:2 * n] = np.eye(n)
    A[n:2 * n, :n] = -K / mass[:, None]
    A[n:2 * n, n:2 * n] = np.diag(-damp / mass)
    A[n:2 * n, -1] = b / mass
    A[-1, -1] = -1.0 / tau
    K0 = np.zeros((N, N + 1))
    K0[:, :N] = A
    K0[-1, N] = 1.0 / tau
    K1 = K0 + (0.5 * dt) * (A @ K0)
    K2 = K0 + (0.5 * dt) * (A @ K1)
    K3 = K0 + dt * (A @ K2)
    mean = (K0 + 2.0 * K1 + 2.0 * K2 + K3) / 6.0
    step = np.full(N, dt)
    step[-1] = tau * (1.0 - e)
    full = step[:, None] * mean
    return full[:, :N], full[:, N]


def stimulus_increment(muscle: Muscle, dt: float) -> float:
    """Activation one stimulus adds in MuJoCo: (1 - e) / (1 - exp(-beta dt)).

    The rig's control 1/(1 - exp(-beta dt)) (:attr:`rig.model.builder.RigModel.impulse_control`)
    meets filterexact's factor 1 - e, e = exp(-dt/tau) rounded to a double;
    the ratio is 1 to within eps/(beta dt) (2e-12 at dt = 1e-5 s), and the map
    copies it. The stimuli of step 0 enter as the initial activation, exactly.
    """
    return (1.0 - _decay(muscle, dt)) * (1.0 / -math.expm1(-muscle.beta * dt))


def _decay(muscle: Muscle, dt: float) -> float:
    tau = 1.0 / muscle.beta                         # dynprm[0], the time constant, s
    return math.exp(-dt / tau)


def lti_form(muscle: Muscle, load: Load, dt: float,
             integrator: str = "implicitfast") -> ModalForm:
    """The block-modal form of :func:`step_matrices` (see :mod:`rig.engines.lti.modal`)."""
    return modal_form(*step_matrices(muscle, load, dt, integrator))


def simulate_lti(conditions: Sequence, *, progress: ProgressFn | None = None,
                 chunk_blocks: int = CHUNK_BLOCKS) -> list[Recording]:
    """Simulate conditions with the exact linear map of MuJoCo's update.

    Takes the same :class:`rig.engines.mujoco.Condition` objects as
    :func:`rig.engines.mujoco.simulate` and returns Recordings with the same fields,
    logging convention and meta keys; ``meta["engine"]`` is ``"lti"``.

    Parameters
    ----------
    conditions : sequence of rig.engines.mujoco.Condition
        The experiments (integrator "implicitfast", "implicit", "euler" or "rk4").
    progress : callable, optional
        Called as ``progress(steps_done, steps_total)`` after each chunk.
    chunk_blocks : int
        Output samples computed at a time (memory bound; the result does not
        depend on it).

    Returns
    -------
    list of Recording
        One per condition, in order.

    Raises
    ------
    ParameterError
        For a bad dt, integrator or average_steps.
    DivergenceError
        Where MuJoCo would flag a bad acceleration (see ``_check_acceleration``),
        or a logged length is non-finite or exceeds ``DIVERGENCE_LIMIT_M``.

    Examples
    --------
    >>> from rig import Load, preset, single_stimulus
    >>> from rig.engines import Condition
    >>> rec = simulate_lti([Condition(preset("plantaris"), Load.isometric(),
    ...                               single_stimulus(0.2))])[0]
    >>> rec.meta["engine"], rec.g_N.size
    ('lti', 10000)
    """
    conditions = list(conditions)
    if isinstance(chunk_blocks, bool) or int(chunk_blocks) != chunk_blocks or chunk_blocks < 1:
        raise ParameterError(f"chunk_blocks = {chunk_blocks!r} is out of range; "
                             "allowed: an integer >= 1")
    for c in conditions:
        _check_condition(c)
    steps = [c.stimulus.n_steps(c.dt) for c in conditions]
    total, done = sum(steps), 0
    out = []
    for c, nstep in zip(conditions, steps):
        def chunk_progress(blocks: int, _done: int = done, _avg: int = c.average_steps,
                           _n: int = nstep) -> None:
            if progress is not None:
                progress(_done + min(_n, blocks * _avg), total)
        out.append(_simulate_one(c, nstep, int(chunk_blocks), chunk_progress))
        done += nstep
        if progress is not None:
            progress(done, total)
    return out


def _check_integrator(integrator: str) -> None:
    if integrator not in LTI_INTEGRATORS:
        raise ParameterError(
            f"integrator = {integrator!r} is not supported by the lti engine; allowed: "
            f"{', '.join(LTI_INTEGRATORS)}")


def _check_condition(c) -> None:
    """What the lti engine adds to a Condition's own checks: its dt, integrators, no variants."""
    check_dt(c.dt)
    _check_integrator(c.integrator)
    check_variants(c, "lti")


def _simulate_one(cond, nstep: int, chunk_blocks: int, progress) -> Recording:
    avg = int(cond.average_steps)
    nout = nstep // avg
    form = lti_form(cond.muscle, cond.load, cond.dt, cond.integrator)
    k = cond.stimulus.step_indices(cond.dt)
    later = k[k > 0]
    n0 = k.size - later.size                       # stimuli of step 0: the initial activation
    initial = None
    if n0:
        initial = np.zeros(form.blocks[0].L.shape[1])
        initial[-1] = float(n0)
    w = np.where(k == 0, 1.0, stimulus_increment(cond.muscle, cond.dt))
    _check_acceleration(cond, k, w)
    with np.errstate(over="ignore", invalid="ignore"):   # a run-away is reported below
        y = block_means(form, later, np.ones(later.size), nout, avg, initial=initial,
                        chunk_blocks=chunk_blocks, progress=progress)
    x1, x, act = y[0], y[1], y[2]
    if cond.load.is_isometric:
        x = np.zeros(nout)
    _check_finite(cond, x1, x, avg)
    return recording_from_logs(cond, node_masses(cond.muscle, cond.load, cond.dt,
                                                 cond.integrator),
                               stimulus_counts(k, 0, nout, avg), x1, x, act, engine="lti")


def _check_acceleration(cond, k: np.ndarray, w: np.ndarray) -> None:
    """Refuse where MuJoCo would flag a bad acceleration (|qacc| > mjMAXVAL).

    MuJoCo checks the explicit acceleration M^-1 f of every step; at a
    stimulus the contractile node's is dominated by the active force, C a / m1
    (a: the activation just after the stimulus, from its exact scalar
    recursion), so that is compared with mjMAXVAL, and the MuJoCo engine's
    refusal (rig.engines.mujoco, DivergenceError) is mirrored.
    """
    if k.size == 0:
        return
    steps, first = np.unique(k, return_index=True)
    add = np.add.reduceat(w, first)
    decay = np.exp(-cond.muscle.beta * cond.dt * np.diff(steps, prepend=steps[0]))
    a, peak, at = 0.0, 0.0, 0
    for i, (d, inc) in enumerate(zip(decay.tolist(), add.tolist())):
        a = a * d + inc
        if a > peak:
            peak, at = a, i
    m1 = node_masses(cond.muscle, cond.load, cond.dt, cond.integrator).m1
    qacc = cond.muscle.C * peak / m1
    if qacc > MUJOCO_MAX_VALUE:
        raise DivergenceError(
            f"condition {cond.name or '(unnamed)'}: the contractile node's acceleration "
            f"C*a/m1 ~ {qacc:.3g} m/s^2 at t = {steps[at] * cond.dt:.6g} s exceeds MuJoCo's "
            f"{MUJOCO_MAX_VALUE:g} (the MuJoCo engine flags it as a bad acceleration) with "
            f"dt = {cond.dt:g} s (lti engine): the node's mass (ki+kp)*dt^2 = {m1:.3g} kg is "
            f"too light for the stimulus force C = {cond.muscle.C:.4g} N: increase dt or "
            "reduce C")


def _check_finite(cond, x1: np.ndarray, x: np.ndarray, avg: int) -> None:
    bad = ~(np.isfinite(x1) & np.isfinite(x)) | (np.abs(x1) > DIVERGENCE_LIMIT_M) \
        | (np.abs(x) > DIVERGENCE_LIMIT_M)
    if bad.any():
        t = int(np.argmax(bad)) * avg * cond.dt
        raise DivergenceError(
            f"condition {cond.name or '(unnamed)'}: the simulation diverged at t = {t:.6g} s "
            f"(non-finite or |x| > {DIVERGENCE_LIMIT_M:g} m) with dt = {cond.dt:g} s and "
            f"integrator {cond.integrator} (lti engine); the state ran away: check the "
            "parameters, or try a smaller dt")
