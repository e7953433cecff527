"""The exact discrete map of MuJoCo's update for the lever, length mode and force mode.

As :mod:`rig.theory.discrete_map` does for the loads: the lever's network is
linear, and so is every step of ``implicitfast`` (and ``implicit``) on it, so
the engine (:mod:`rig.engines.lever`, :mod:`rig.engines.lever_force`) can be held
to this map to round-off; that separates what MuJoCo does from the step error
(which the closed forms of :mod:`rig.theory.lever` measure). The maps reuse
:func:`rig.theory.discrete_map.step_matrices` for the network's part and add
the lever's input column.

Length mode (mocap lever, ki a spatial tendon from it to node 1)
-----------------------------------------------------------------
The state is z = (x1, v1, a), as in the isometric network (m1 = (ki + kp) dt^2,
stiffness ki + kp, damping B, actuator -C). Rollout writes the lever's position
x_k before step k, so mj_forward's force on node 1 is
f_k = -(ki + kp) x1_k - B v1_k - C a_k + ki x_k, and implicitfast's step
(m1 + h B)(v1_{k+1} - v1_k) = h f_k, x1_{k+1} = x1_k + h v1_{k+1}:

    z_{k+1} = A z_k + b u_k + b_x x_k,   b_x = (h^2 ki, h ki, 0)/(m1 + h B),

A and b those of the isometric load (:func:`step_matrices` with
``Load.isometric()`` and the same m1). The transducer is F_k = ki (x_k - x1_k).

Force mode (motor on the load slider x, ke = D = 0)
---------------------------------------------------
The state is z = (x1, x, v1, v, a), the load network with ke = 0, D = 0 and
m2 = max(lever inertia, ki dt^2) (``Load(ke=0, M=inertia)``); the motor adds
the commanded force F_cmd,k to x's force row (gear +1, gain 1, no dynamics,
no velocity derivative: implicitfast's qDeriv is still -diag(B, 0)):

    z_{k+1} = A z_k + b u_k + b_F F_cmd,k,
    b_F = h (Mass + h D)^-1 e_x on the velocities, h times that on the positions.

The transducer is the muscle's force at the lever, F_k = ki (x_k - x1_k) (Eq. 20),
which is F_cmd - m2 x'' by x's own equation: the difference is the lever
node's inertial force.

Stimuli as everywhere in the rig: a_0 = the stimuli of step 0 (or the state
carried in), the control of step k is (stimuli of step k+1) times
1/(1 - e^{-beta dt}).

Examples
--------
>>> from rig.model.params import preset
>>> lmap = length_map(preset("plantaris"), 2e-5)
>>> lmap.A.shape, bool(lmap.spectral_radius < 1)
((3, 3), True)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rig.errors import ParameterError, check_range
from rig.model.params import Load, Muscle
from rig.theory.discrete_map import DiscreteMap, step_matrices

__all__ = ["LeverMap", "LeverMapRecording", "length_map", "force_map", "run_lever_map"]

#: Integrators whose lever update is written down here (the lever refuses the others).
LEVER_MAP_INTEGRATORS = ("implicitfast", "implicit")


@dataclass(frozen=True, eq=False)
class LeverMap:
    """One step of the lever under ``integrator``: z+ = A z + b u + b_in w (module docstring).

    Attributes
    ----------
    dmap : DiscreteMap
        The network's own map (A, b, impulse_control) from :func:`step_matrices`.
    b_in : numpy.ndarray
        Response of z+ to the lever's input of the step: the length x_k (m) in
        length mode, the commanded force F_cmd,k (N) in force mode.
    mode : {"length", "force"}
        Which lever.
    """

    dmap: DiscreteMap
    b_in: np.ndarray
    mode: str

    @property
    def A(self) -> np.ndarray:
        """The step matrix on z."""
        return self.dmap.A

    @property
    def spectral_radius(self) -> float:
        """max |eigenvalue of A|: the map is stable when < 1."""
        return self.dmap.spectral_radius

    @property
    def n_dof(self) -> int:
        """1 (length mode: x1) or 2 (force mode: x1, x)."""
        return self.dmap.network.n_dof


def _check(muscle: Muscle, dt: float, integrator: str) -> float:
    if not isinstance(muscle, Muscle):
        raise ParameterError(f"muscle = {muscle!r} is not a rig.Muscle", arguments=("muscle",))
    if integrator not in LEVER_MAP_INTEGRATORS:
        raise ParameterError(f"integrator = {integrator!r} has no lever map here; allowed: "
                             f"{', '.join(LEVER_MAP_INTEGRATORS)}", arguments=("integrator",))
    return check_range("dt", dt, "s", low=0.0)


def _input_column(dmap: DiscreteMap, force_on_dofs: np.ndarray) -> np.ndarray:
    """z+ response to a generalised force (per unit input) held over one implicit step."""
    net, h, n = dmap.network, dmap.dt, dmap.network.n_dof
    dv = h * np.linalg.solve(net.mass + h * net.damping, force_on_dofs)
    col = np.zeros(2 * n + 1)
    col[n:2 * n] = dv
    col[:n] = h * dv
    return col


def length_map(muscle: Muscle, dt: float, integrator: str = "implicitfast",
               m1: float | None = None) -> LeverMap:
    """The length-mode map (module docstring).

    Parameters
    ----------
    muscle : Muscle
        Parameters (SI).
    dt : float
        Timestep, s.
    integrator : {"implicitfast", "implicit"}
        MuJoCo's integrator.
    m1 : float, optional
        Node mass, kg (default the rig's (ki + kp) dt^2, ``lever_node_mass``).
    """
    h = _check(muscle, dt, integrator)
    masses = None if m1 is None else (check_range("m1", m1, "kg"), float("nan"))
    dmap = step_matrices(muscle, Load.isometric(), h, integrator, masses)
    return LeverMap(dmap=dmap, b_in=_input_column(dmap, np.array([muscle.ki])), mode="length")


def force_map(muscle: Muscle, dt: float, integrator: str = "implicitfast",
              lever_inertia_kg: float | None = None) -> LeverMap:
    """The force-mode map: node masses m1 = (ki + kp) dt^2, m2 = max(inertia, ki dt^2).

    Parameters
    ----------
    muscle : Muscle
        Parameters (SI).
    dt : float
        Timestep, s.
    integrator : {"implicitfast", "implicit"}
        MuJoCo's integrator.
    lever_inertia_kg : float, optional
        The lever's inertia as a mass on x, kg (None: 0, the ideal lever).
    """
    h = _check(muscle, dt, integrator)
    inertia = 0.0 if lever_inertia_kg is None else check_range(
        "lever_inertia_kg", lever_inertia_kg, "kg", low=0.0, low_inclusive=True)
    dmap = step_matrices(muscle, Load(ke=0.0, M=inertia), h, integrator)
    return LeverMap(dmap=dmap, b_in=_input_column(dmap, np.array([0.0, 1.0])), mode="force")


@dataclass(frozen=True, eq=False)
class LeverMapRecording:
    """The map's rows, row k = the state at t_k before that step (the engine's convention).

    Attributes
    ----------
    force_N : numpy.ndarray
        Transducer ki (x - x1), N.
    x_m, x1_m : numpy.ndarray
        Whole-muscle length change x (the command in length mode) and x1, m.
    active_N : numpy.ndarray
        C a, N.
    states : numpy.ndarray
        (n + 1, 2 n_dof + 1): z_0 ... z_n (the last one after the last step).
    """

    force_N: np.ndarray
    x_m: np.ndarray
    x1_m: np.ndarray
    active_N: np.ndarray
    states: np.ndarray


def run_lever_map(lmap: LeverMap, inputs, counts, z0=None) -> LeverMapRecording:
    """Iterate the lever's map step by step in float64 (the reference).

    Parameters
    ----------
    lmap : LeverMap
        The step map.
    inputs : 1-D array
        The lever's input per step: x_k (m, length mode) or F_cmd,k (N, force mode).
    counts : 1-D array of int
        Stimuli per step, same length; counts[0] goes into a_0 when ``z0`` is None.
    z0 : array, optional
        Initial state (module docstring's z); default at rest with a_0 = counts[0].
        Given, counts[0] is not added (the state carries step 0's stimuli).
    """
    w = np.asarray(inputs, dtype=float)
    c = np.asarray(counts, dtype=float)
    if w.ndim != 1 or w.shape != c.shape or w.size == 0:
        raise ParameterError(f"inputs ({w.shape}) and counts ({c.shape}) must be 1-D of one "
                             "non-empty length, one value per step", arguments=("inputs", "counts"))
    n = w.size
    A, b_in = lmap.A, lmap.b_in
    bu = lmap.dmap.b * lmap.dmap.impulse_control
    z = lmap.dmap.initial_state(c[0]) if z0 is None else np.array(z0, dtype=float)
    if z.shape != (2 * lmap.n_dof + 1,) or not np.all(np.isfinite(z)):
        raise ParameterError(f"z0 has shape {z.shape} or non-finite values; allowed: "
                             f"{2 * lmap.n_dof + 1} finite values (module docstring's z)",
                             arguments=("z0",))
    Z = np.empty((n + 1, z.size))
    nxt = np.append(c[1:], 0.0)
    for k in range(n):
        Z[k] = z
        z = A @ z + b_in * w[k]
        if nxt[k]:
            z = z + bu * nxt[k]
    Z[n] = z
    x1 = Z[:n, 0]
    x = w.copy() if lmap.mode == "length" else Z[:n, 1]
    return LeverMapRecording(force_N=_ki(lmap) * (x - x1), x_m=x, x1_m=x1.copy(),
                             active_N=lmap.dmap.network.C * Z[:n, -1],
                             states=Z)


def _ki(lmap: LeverMap) -> float:
    """ki from the network's muscle-force row (-ki on x1)."""
    return -float(lmap.dmap.network.muscle_force[0])
