"""The lever's network with its node mass: what MuJoCo steps in length mode.

The closed form of :mod:`rig.theory.lever` is the massless model (Eq. 1 with
x imposed). The engine's length mode (issue 22) moves a mocap body along the
commanded x and hangs the series spring ki (a spatial tendon) from it to the
contractile node, which keeps the node mass m1 of the rig's rule
(rig.model.builder.node_masses: (ki + kp) dt^2 for implicitfast, the
isometric case's m1). As :func:`rig.theory.closed_form.network_tf` does for the
loads, this module gives that network's transfer functions and its exact
time-domain response, so that the engine can be held to them; with m1 = 0 they
are Hx and Hu of :mod:`rig.theory.lever` exactly.

Node equation (Eq. 1 with a mass m1 at the inner node, x imposed; SI)::

    m1 x1'' + B x1' + kp x1 + C a = ki (x - x1),     a' = -beta a, a += 1 per stimulus

so with Q1(s) = m1 s^2 + B s + kp + ki and F = ki (x - x1) (the lever's force channel):

    Hx_m(s) = ki (m1 s^2 + B s + kp) / Q1(s) = ki - ki^2/Q1(s),
    Hu_m(s) = ki C / ((s + beta) Q1(s)).

Hu_m is closed_form.network_tf's isometric ``"g"`` with the same m1: holding x
at 0 is the isometric network.

Time domain: the state z = (x1, v1, a) obeys z' = F z + g x(t) with
F = [[0, 1, 0], [-(kp+ki)/m1, -B/m1, -C/m1], [0, 0, -beta]], g = (0, ki/m1, 0).
For x linear on an interval of length h (x = x_j + s tau), the augmented state
(z, x, s) obeys a constant linear ODE, so z(t_j + h) is the first three rows of
expm(M h) (z_j, x_j, s) with M = [[F, g, 0], [0, 0, 1], [0, 0, 0]]: exact for a
piecewise-linear x, as the massless :func:`rig.theory.lever.force_imposed` is.
A stimulus inside an interval splits it. The muscle rests at x = 0 before t[0].

Examples
--------
>>> from rig.model.params import preset
>>> m = preset("plantaris")
>>> num, den = lever_network_tf(m, 0.0, "x")
>>> bool(np.allclose(num, [m.ki * m.B, m.ki * m.kp]) and np.allclose(den, [m.B, m.kp + m.ki]))
True
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from rig.errors import ParameterError, check_range
from rig.model.params import Muscle
from rig.theory import lever

__all__ = ["LeverNetwork", "lever_network", "lever_network_tf", "lever_node_mass",
           "network_force"]

INPUTS = ("x", "u")


@dataclass(frozen=True, eq=False)
class LeverNetwork:
    """The length-mode network, one node: ``mass x1'' = -stiffness x1 - damping x1' + actuator a
    + length_input x``, force ``F = force_feedthrough x + force_row x1`` (SI).

    Attributes
    ----------
    mass : float
        Node mass m1, kg.
    stiffness, damping : float
        ki + kp (N/m) and B (N*s/m) on the node.
    actuator : float
        Generalised force per unit activation on x1, -C, N (a tension).
    length_input : float
        Force on the node per metre of imposed x, ki, N/m.
    force_feedthrough, force_row : float
        ki and -ki, N/m: F = ki (x - x1).
    beta : float
        Active-state rate, 1/s.
    """

    mass: float
    stiffness: float
    damping: float
    actuator: float
    length_input: float
    force_feedthrough: float
    force_row: float
    beta: float


def lever_network(muscle: Muscle, m1: float) -> LeverNetwork:
    """The network's coefficients for a node mass ``m1`` (kg, >= 0)."""
    m1 = check_range("m1", m1, "kg", low=0.0, low_inclusive=True)
    ki = muscle.ki
    return LeverNetwork(mass=m1, stiffness=ki + muscle.kp, damping=muscle.B,
                        actuator=-muscle.C, length_input=ki, force_feedthrough=ki,
                        force_row=-ki, beta=muscle.beta)


def lever_node_mass(muscle: Muscle, dt: float, integrator: str = "implicitfast") -> float:
    """The rig's node-1 mass for a timestep (rig.model.builder.node_masses, isometric m1), kg."""
    from rig.model.builder import node_masses  # local: rig.model.builder builds MuJoCo models
    from rig.model.params import Load
    return float(node_masses(muscle, Load.isometric(), check_range("dt", dt, "s"),
                             integrator).m1)


def lever_network_tf(muscle: Muscle, m1: float, input: str) -> tuple[np.ndarray, np.ndarray]:
    """Transfer function ``(num, den)`` of the lever's force F = ki (x - x1).

    Parameters
    ----------
    m1 : float
        Node mass, kg (>= 0; 0 gives :func:`rig.theory.lever.tf_Hx` / ``tf_Hu``).
    input : {"x", "u"}
        Imposed length (Hx_m, N/m) or stimulus train (Hu_m, N*s per impulse).
    """
    net = lever_network(muscle, m1)
    if input not in INPUTS:
        raise ParameterError(f"input = {input!r} is not allowed; allowed: 'x', 'u'",
                             arguments=("input",))
    q1 = np.trim_zeros(np.array([net.mass, net.damping, net.stiffness]), "f")
    if input == "u":
        return np.array([muscle.ki * muscle.C]), np.polymul([1.0, muscle.beta], q1)
    ki = muscle.ki
    return ki * np.polysub(q1, [ki]), q1


def _augmented(net: LeverNetwork) -> np.ndarray:
    """M of the module docstring: d/dt (x1, v1, a, x, slope)."""
    m = net.mass
    M = np.zeros((5, 5))
    M[0, 1] = 1.0
    M[1, :4] = [-net.stiffness / m, -net.damping / m, net.actuator / m, net.length_input / m]
    M[2, 2] = -net.beta
    M[3, 4] = 1.0
    return M


def network_force(muscle: Muscle, m1: float, t, x, stimulus_times_s=()) -> np.ndarray:
    """Force of the lever's network for an imposed length and a train, N.

    Exact for x linear between the samples (see the module docstring); with
    m1 = 0 it is :func:`rig.theory.lever.force_imposed`.

    Parameters
    ----------
    muscle : Muscle
        Parameters (SI).
    m1 : float
        Node mass, kg (>= 0).
    t : 1-D array, s
        Strictly increasing sample times (rest at x = 0 before t[0]).
    x : 1-D array (m) or callable x(t) -> m
        Imposed length change, linear between the samples.
    stimulus_times_s : array, s, optional
        Stimuli, anywhere (one impulse each; a repeated time is several).
    """
    net = lever_network(muscle, m1)
    if net.mass == 0.0:
        return lever.force_imposed(muscle, t, x, stimulus_times_s)
    t = np.atleast_1d(np.asarray(t, dtype=float))
    if t.ndim != 1 or not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        raise ParameterError("t must be a 1-D array of strictly increasing finite times in s",
                             arguments=("t",))
    xs = np.asarray(x(t) if callable(x) else x, dtype=float)
    if xs.shape != t.shape or not np.all(np.isfinite(xs)):
        raise ParameterError(f"x must be finite lengths in m, one per sample of t ({t.size})",
                             arguments=("x",))
    stim = np.sort(np.ravel(np.asarray(stimulus_times_s, dtype=float)))
    if not np.all(np.isfinite(stim)):
        raise ParameterError("stimulus_times_s must be finite times in s",
                             arguments=("stimulus_times_s",))
    M = _augmented(net)
    h0 = float(np.median(np.diff(t))) if t.size > 1 else 0.0
    step = scipy.linalg.expm(M * h0)

    def advance(w: np.ndarray, tau: float) -> np.ndarray:
        if tau <= 0.0:
            return w
        # a grid step equal to h0 but for round-off (1e-10 of it moves F by ~1e-12
        # of its swing) reuses expm(M h0); any other piece gets its own
        if abs(tau - h0) <= 1e-10 * h0:
            return step @ w
        return scipy.linalg.expm(M * tau) @ w

    w = np.zeros(5)                          # (x1, v1, a, x, slope): at rest, x = 0
    now = stim[0] if stim.size and stim[0] < t[0] else t[0]
    k = 0
    out = np.empty_like(t)
    for j in range(t.size):
        while k < stim.size and stim[k] <= t[j]:     # stimuli up to and at this sample
            w = advance(w, stim[k] - now)
            now = stim[k]
            w[2] += 1.0
            k += 1
        w = advance(w, t[j] - now)
        now = t[j]
        w[3] = xs[j]                                 # x at the sample (a step at t[0])
        w[4] = (xs[j + 1] - xs[j]) / (t[j + 1] - t[j]) if j + 1 < t.size else 0.0
        out[j] = net.force_feedthrough * xs[j] + net.force_row * w[0]
    return out
