"""The ``mjx`` engine: the rig's MuJoCo model stepped by MuJoCo XLA (MJX).

The same compiled model as :func:`rig.engines.mujoco.simulate` (built by
:func:`rig.model.builder.build`, node masses included) is put on the XLA device with
``mujoco.mjx.put_model`` and stepped by ``mjx.step`` in float64
(``jax.enable_x64``, a context around the engine's own call: the user's JAX
setting is left as it was), inside one jitted ``lax.scan`` per chunk of steps,
vmapped over the conditions of a group (same integrator, layout, length and
averaging; their parameters may differ). With several XLA devices (on a CPU:
``XLA_FLAGS=--xla_force_host_platform_device_count=N`` set before JAX is
imported) the conditions are sharded across them.

Conventions (as :mod:`rig.engines.mujoco`):

- the initial activation holds the stimuli of step 0; the control of step k
  adds the stimuli of step k+1, u_k = c[k+1] / (1 - exp(-beta*dt)), which
  ``filterexact`` turns into exactly +1 of active state per stimulus;
- row k of the log is the state at t_k, before the motion of step k: the
  joint positions x1, x (qpos at t_k, what the ``jointpos`` sensors read) and
  the actuator force C*a at t_k, formed as MuJoCo's forward pass forms it
  (gain * act: fixed gain, no bias), which is what the ``actuatorfrc`` sensor
  reads (MJX skips its acceleration-stage sensors when there are no
  constraints, and after an RK4 step ``actuator_force`` holds the last stage);
- with ``average_steps`` = B each sample is the mean over the steps
  [bB, (b+1)B), accumulated inside the scan (sequential sum, so it differs
  from the C engine's numpy mean by round-off only);
- transducer and muscle force as in :func:`rig.engines.mujoco.simulate`
  (g = -ke*x, Eq. 6; f = ki*(x - x1), Eq. 20; ki*x2 when isometric).

MJX runs ``implicitfast``, ``euler`` and ``rk4``; MuJoCo's ``implicit`` and
``discrete`` integrators are not implemented in MJX and are refused.

Requires the extra ``[mjx]``: ``pip install 'virtual-muscle-rig[mjx]'``
(mujoco-mjx with JAX). mujoco-mjx 3.17.0 runs beside mujoco 4.0.x.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import mujoco
import numpy as np

from rig.errors import DivergenceError, ParameterError
from rig.model.builder import RigModel
from rig.io.recording import Recording
from rig.model.stimulus import stimulus_counts
from rig.engines.base import DIVERGENCE_LIMIT_M, build_condition

#: Integrators MJX implements (MuJoCo's ``implicit`` and ``discrete`` are absent).
MJX_INTEGRATORS = ("implicitfast", "euler", "rk4")
#: Most steps per jitted scan call (progress granularity; the last chunk is
#: padded, so every call of a group has the same shape and compiles once).
CHUNK_STEPS = 100_000
#: Bound on the logged floats per chunk (conditions x samples x 4), which
#: bounds host memory for large batches (32 MB of float64).
CHUNK_FLOATS = 4_000_000
#: Blocks per iteration of the jitted loop for large work: ~25 % less CPU per
#: step than a plain loop on 2 CPU cores (64 conditions), ~3 s more to compile.
SCAN_UNROLL = 4
#: Condition-steps of a group from which the loop is unrolled (below, compile
#: time dominates).
UNROLL_MIN_WORK = 2_000_000
#: What to install when MJX is missing.
INSTALL_HINT = "pip install 'virtual-muscle-rig[mjx]'"

ProgressFn = Callable[[int, int], None]

_JAX = None      # (jax, jnp, mjx) once imported
_RUNNERS: dict = {}


def _import_mjx():
    """Import JAX and MJX, or raise ParameterError with the install hint."""
    global _JAX
    if _JAX is None:
        import contextlib
        import io
        try:
            # mujoco.mjx prints "Failed to import warp" on stdout when the optional
            # MuJoCo Warp is absent; stdout carries the rig's JSON, so keep it clean.
            with contextlib.redirect_stdout(io.StringIO()):
                import jax
                import jax.numpy as jnp
                from mujoco import mjx
        except ImportError as exc:
            raise ParameterError(
                f"engine = 'mjx' needs mujoco-mjx and JAX, which are not installed ({exc}); "
                f"install them with {INSTALL_HINT}") from None
        _JAX = (jax, jnp, mjx)
    return _JAX


def simulate_mjx(conditions: Sequence, *, progress: ProgressFn | None = None,
                 chunk_steps: int = CHUNK_STEPS) -> list[Recording]:
    """Simulate conditions with MuJoCo XLA (MJX) in float64.

    Takes the same :class:`rig.engines.mujoco.Condition` objects as
    :func:`rig.engines.mujoco.simulate` and returns Recordings with the same fields,
    logging convention and meta keys, with ``meta["engine"] = "mjx"``.

    Parameters
    ----------
    conditions : sequence of rig.engines.mujoco.Condition
        The experiments (integrator ``"implicitfast"``, ``"euler"`` or ``"rk4"``).
    progress : callable, optional
        Called as ``progress(steps_done, steps_total)`` after each chunk.
    chunk_steps : int
        Most steps per jitted call (the result does not depend on it).

    Returns
    -------
    list of Recording
        One per condition, in order.

    Raises
    ------
    ParameterError
        If mujoco-mjx/JAX are missing, for an integrator or model element MJX
        does not implement, or a bad ``average_steps``.
    DivergenceError
        If a logged length is non-finite or exceeds ``DIVERGENCE_LIMIT_M``.

    Examples
    --------
    >>> from rig import Load, preset, single_stimulus
    >>> from rig.engines import Condition
    >>> rec = simulate_mjx([Condition(preset("plantaris"), Load.isometric(),
    ...                               single_stimulus(0.2))])[0]   # doctest: +SKIP
    >>> rec.meta["engine"], rec.g_N.size                            # doctest: +SKIP
    ('mjx', 10000)
    """
    conditions = list(conditions)
    if isinstance(chunk_steps, bool) or int(chunk_steps) != chunk_steps or chunk_steps < 1:
        raise ParameterError(f"chunk_steps = {chunk_steps!r} is out of range; "
                             "allowed: an integer >= 1")
    for c in conditions:
        _check_condition(c)
    if not conditions:
        return []
    jax, _, mjx = _import_mjx()
    # Round-off agreement with the C engine needs float64 throughout: x64 is on
    # for this call only (a thread-local context), so the user's setting stays.
    with jax.enable_x64(True):
        return _simulate_all(jax, mjx, conditions, progress, int(chunk_steps))


def _simulate_all(jax, mjx, conditions: list, progress: ProgressFn | None,
                  chunk_steps: int) -> list[Recording]:
    rigs = [build_condition(c) for c in conditions]
    models = [_put_model(mjx, c, r) for c, r in zip(conditions, rigs)]
    steps = [c.stimulus.n_steps(c.dt) for c in conditions]
    groups: dict[tuple, list[int]] = {}
    for i, (c, m) in enumerate(zip(conditions, models)):
        treedef = jax.tree_util.tree_structure(m)
        groups.setdefault((treedef, steps[i], int(c.average_steps)), []).append(i)
    total, done = sum(steps), 0
    out: list[Recording | None] = [None] * len(conditions)
    for (_, nstep, avg), idx in groups.items():
        def group_progress(k: int, _done: int = done, _nb: int = len(idx)) -> None:
            if progress is not None:
                progress(_done + k * _nb, total)
        logs = _simulate_group([conditions[i] for i in idx], [rigs[i] for i in idx],
                               [models[i] for i in idx], nstep, avg, chunk_steps,
                               group_progress)
        for j, i in enumerate(idx):
            out[i] = _recording(conditions[i], rigs[i], nstep, avg,
                                logs[0][j], logs[1][j], logs[2][j])
        done += nstep * len(idx)
    return out  # type: ignore[return-value]


def _check_condition(c) -> None:
    """What the mjx engine adds to a Condition's own checks: its integrators."""
    if c.integrator not in MJX_INTEGRATORS:
        raise ParameterError(
            f"integrator = {c.integrator!r} is not supported by the mjx engine; allowed: "
            f"{', '.join(MJX_INTEGRATORS)} (MJX does not implement MuJoCo's "
            "implicit or discrete integrators)")


def _put_model(mjx, cond, rig: RigModel):
    m = rig.model
    # as ints: `enum == numpy.int32` is False in mujoco's bindings, so `in` would never match
    gains = (int(mujoco.mjtGain.mjGAIN_FIXED), int(mujoco.mjtGain.mjGAIN_AFFINE))
    if m.nu != 1 or int(m.actuator_gaintype[0]) not in gains \
            or m.actuator_biastype[0] != mujoco.mjtBias.mjBIAS_NONE:
        raise ParameterError(
            f"condition {cond.name or '(unnamed)'}: the mjx engine logs the active force of "
            "the rig's one actuator with a fixed or affine gain and no bias; "
            'allowed: engine="mujoco"')
    # MJX (3.17) silently ignores polynomial stiffness/damping: refuse rather than mislead.
    if any(np.any(getattr(m, k)) for k in ("tendon_stiffnesspoly", "tendon_dampingpoly",
                                           "jnt_stiffnesspoly", "dof_dampingpoly")
           if hasattr(m, k)):
        raise ParameterError(
            f"condition {cond.name or '(unnamed)'}: the mjx engine ignores tendon polynomial "
            'stiffness and damping (ki2 ... B3); allowed: engine="mujoco"',
            arguments=("ki2", "B3"))
    if m.actuator_gaintype[0] == mujoco.mjtGain.mjGAIN_AFFINE and cond.integrator == "rk4":
        raise ParameterError(f"condition {cond.name or '(unnamed)'}: fv_vmax with the rk4 "
                             "integrator on the mjx engine is not supported; allowed: "
                             'integrator="implicitfast"', arguments=("fv_vmax",))
    try:
        return mjx.put_model(rig.model)
    except NotImplementedError as exc:
        raise ParameterError(
            f"condition {cond.name or '(unnamed)'}: the model uses an element or option "
            f"that MJX does not implement ({exc}); use engine 'mujoco'") from None


def _batch(jax, models):
    """Stack the model leaves that differ between conditions; share the rest.

    Returns the leaves (batched ones with a leading condition axis), their
    vmap axes (0 or None) and the tree structure.
    """
    flat = [jax.tree_util.tree_flatten(m) for m in models]
    treedef = flat[0][1]
    leaves, axes = [], []
    for column in zip(*(f[0] for f in flat)):
        first = np.asarray(column[0])
        if all(np.array_equal(first, np.asarray(v)) for v in column[1:]):
            leaves.append(column[0])
            axes.append(None)
        else:
            leaves.append(np.stack([np.asarray(v) for v in column]))
            axes.append(0)
    return leaves, tuple(axes), treedef


def _runner(treedef, axes, qadr: tuple, avg: int, sharded: bool, unroll: int,
            affine: bool = False):
    """The jitted chunk function for one group layout (cached: compiles once)."""
    key = (treedef, axes, qadr, avg, sharded, unroll, affine)
    if key in _RUNNERS:
        return _RUNNERS[key]
    jax, jnp, mjx = _import_mjx()

    def one(m, d, ctrl):
        # ctrl: (blocks, avg). Returns the new data and per block the sums of
        # (x1, x, C*a) and the largest |x1|, |x| (NaN-propagating).
        def step(carry, u):
            d, acc, big = carry
            q = d.qpos
            x1 = q[qadr[0]]
            x = q[qadr[1]] if len(qadr) > 1 else jnp.zeros_like(x1)
            # C*a at t_k, the product MuJoCo's forward pass forms (fixed gain, no
            # bias); read from the data after the step it would be RK4's last stage.
            force = m.actuator_gainprm[0, 0] * d.act[0]
            new = mjx.step(m, d.replace(ctrl=jnp.reshape(u, (1,))))
            if affine:      # gain C - (C/vmax) u: MuJoCo's own actuator_force at t_k
                force = new.actuator_force[0]
            # a few index fields come back int64 under x64: keep the carry's dtypes
            d = jax.tree_util.tree_map(lambda v, old: v.astype(old.dtype), new, d)
            y = jnp.stack([x1, x, force])
            big = jnp.maximum(big, jnp.maximum(jnp.abs(x1), jnp.abs(x)))
            return (d, acc + y, big), None

        def block(d, us):
            zero = jnp.zeros(3, dtype=d.qpos.dtype)
            (d, acc, big), _ = jax.lax.scan(step, (d, zero, zero[0]), us)
            return d, (acc / avg, big)

        d, (mean, big) = jax.lax.scan(block, d, ctrl, unroll=unroll)
        return d, mean, big

    def chunk(leaves, d, ctrl):
        m = jax.tree_util.tree_unflatten(treedef, leaves)
        m_axes = jax.tree_util.tree_unflatten(treedef, list(axes))
        return jax.vmap(one, in_axes=(m_axes, 0, 0))(m, d, ctrl)

    fn = jax.jit(chunk)
    _RUNNERS[key] = fn
    return fn


def _simulate_group(conds, rigs, models, nstep, avg, chunk_steps, progress):
    jax, jnp, mjx = _import_mjx()
    nb = len(conds)
    devices = jax.devices()
    ndev = min(len(devices), nb)
    nbp = -(-nb // ndev) * ndev                     # pad to a multiple of the devices
    pad = nbp - nb
    leaves, axes, treedef = _batch(jax, models + models[-1:] * pad)
    model = rigs[0].model
    jids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in ("x1", "x")]
    qadr = tuple(int(model.jnt_qposadr[j]) for j in jids if j >= 0)   # (x1,) when isometric
    nout = nstep // avg
    blocks = max(1, min(max(1, chunk_steps // avg), CHUNK_FLOATS // (4 * nbp)))
    blocks = min(blocks, max(1, -(-nstep // avg)))
    n_chunk = blocks * avg
    idx = [c.stimulus.step_indices(c.dt) for c in conds]
    impulse = np.array([r.impulse_control for r in rigs] + [0.0] * pad)

    # Initial data from a fresh MjData (put_data copies, nothing to compile),
    # broadcast over the conditions on the host; act(0) holds the stimuli of step 0.
    d0 = mjx.put_data(model, mujoco.MjData(model))
    d = jax.tree_util.tree_map(lambda v: np.array(np.broadcast_to(np.asarray(v), (nbp,) + np.shape(v))), d0)
    d = d.replace(act=np.array([r.initial_activation(np.count_nonzero(k == 0))
                                for r, k in zip(rigs, idx)] + [0] * pad,
                               dtype=float)[:, None])
    # Inputs placed as the outputs come back (committed, same sharding), so that
    # the second chunk hits the first chunk's compiled program.
    sharded = ndev > 1
    if sharded:
        mesh = jax.sharding.Mesh(np.array(devices[:ndev]), ("c",))
        split = jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec("c"))
        whole = jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec())
    else:
        split = whole = jax.sharding.SingleDeviceSharding(devices[0])
    leaves = [jax.device_put(v, split if a == 0 else whole) for v, a in zip(leaves, axes)]
    d = jax.device_put(d, split)
    unroll = SCAN_UNROLL if nbp * nstep >= UNROLL_MIN_WORK else 1
    affine = any(r.model.actuator_gaintype[0] == mujoco.mjtGain.mjGAIN_AFFINE for r in rigs)
    run = _runner(treedef, axes, qadr, avg, sharded, unroll, affine)

    logs = np.empty((3, nbp, nout))
    start = 0
    while start < nstep:
        n = min(n_chunk, nstep - start)
        ctrl = np.zeros((nbp, n_chunk))
        for b, k in enumerate(idx):
            # ctrl of step k adds the stimuli of step k+1 (act(t_{k+1}) holds them)
            ctrl[b, :n] = stimulus_counts(k, start + 1, n) * impulse[b]   # as the mujoco engine
        ctrl = jax.device_put(ctrl.reshape(nbp, blocks, avg), split)
        d, mean, big = run(leaves, d, ctrl)
        mean, big = np.asarray(mean), np.asarray(big)
        o, m = start // avg, min(blocks, nout - start // avg)
        _check_finite(conds, big[:nb, :-(-n // avg)], start, avg)   # blocks holding real steps
        logs[:, :, o:o + m] = np.moveaxis(mean[:, :m, :], 2, 0)
        start += n
        progress(start)
    return logs[:, :nb]


def _check_finite(conds, big: np.ndarray, start: int, avg: int) -> None:
    bad = ~np.isfinite(big) | (big > DIVERGENCE_LIMIT_M)
    if not bad.any():
        return
    b, blk = np.unravel_index(int(np.argmax(bad)), bad.shape)
    cond = conds[b]
    t = (start + blk * avg) * cond.dt
    raise DivergenceError(
        f"condition {cond.name or '(unnamed)'}: the simulation diverged within "
        f"{avg * cond.dt:.6g} s from t = {t:.6g} s (non-finite or |x| > "
        f"{DIVERGENCE_LIMIT_M:g} m) with dt = {cond.dt:g} s and integrator "
        f"{cond.integrator} (mjx engine); the state ran away: check the parameters, or "
        "try a smaller dt")


def _recording(cond, rig: RigModel, nstep: int, avg: int, x1, x, act) -> Recording:
    # The C engine's own builder, so that fields and meta keys are the same.
    from rig.engines.base import recording_from_logs
    nout = nstep // avg
    binned = stimulus_counts(cond.stimulus.step_indices(cond.dt), 0, nout, avg)
    if cond.load.is_isometric:
        x = np.zeros(nout)
    return recording_from_logs(cond, rig.masses, binned, np.ascontiguousarray(x1),
                               np.ascontiguousarray(x), np.ascontiguousarray(act),
                               engine="mjx")


__all__ = ["MJX_INTEGRATORS", "simulate_mjx"]
