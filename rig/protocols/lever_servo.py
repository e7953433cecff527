"""The lever's own bandwidth: the length the muscle sees behind the commanded one.

A real dual-mode lever in length mode is a position servo: its arm follows the
command with a lag (in workloopR's ``workloop.ddf`` the measured length trails
the command by about 1.7 ms at 28 Hz). The rig's lever is exact by construction
(a mocap body, :mod:`rig.engines.lever`); ``lever_bandwidth_hz`` gives it a
servo. The model, and it is a model, not a measured transfer function: a
critically damped second-order low-pass,

    L(s) = w0**2 / (s + w0)**2,   w0 = 2 pi f_c / sqrt(sqrt(2) - 1),

so that |L(i 2 pi f_c)| = 1/sqrt(2) (-3 dB at f_c). Why this shape: an Aurora
300-series lever, tuned, answers a length step with a rise and no overshoot
(its makers quote a step response time), which a critically damped pair of
poles gives with one parameter; its low-frequency lag is 2/w0 (arg L(i w) =
-2 atan(w/w0)), about 0.205/f_c s. It reproduces the lag of workloopR's file
(1.745 ms at 28 Hz: f_c = 116.5 Hz) but not its gain (the file's AI0 reads
0.39 % above AO0, the model 2.3 % below): docs/lever.md.

On the step grid the filter is applied exactly: scipy.signal.cont2discrete's
first-order hold (``method="foh"``), the discrete-time solution of the
filter's ODE for the command linear between steps (the lever engine and
:func:`rig.theory.lever.force_imposed` hold it so too). The lever starts at
rest at the program's first value (x_seen[0] = x_cmd[0], its velocity 0), as a
lab's lever sits at its starting length; since L's impulse response is
non-negative with unit area, |x_seen| <= max |x_cmd| (the lever's range holds).

Allowed: 0 < f_c <= 1/(10 dt) (5 kHz at the default 2e-5 s step). Above that
the servo's rise (10 % to 90 %: 3.36/w0 = 0.34/f_c) is under about 3.4 steps,
a shape the step grid does not resolve; such a lever is the ideal one to within
the step's own error: leave the option out (None).
"""

from __future__ import annotations

import math

import numpy as np

from rig.errors import ParameterError

__all__ = ["SERVO_STEPS", "servo_omega", "servo_response", "servo_lag_s",
           "check_bandwidth", "follow_command", "bandwidth_for_lag"]

SERVO_STEPS = 10
"""The fewest steps per period of f_c the rig allows (f_c <= 1/(SERVO_STEPS dt))."""


def servo_omega(bandwidth_hz: float) -> float:
    """w0 of the critically damped pair with its -3 dB point at ``bandwidth_hz``, rad/s."""
    return 2.0 * math.pi * float(bandwidth_hz) / math.sqrt(math.sqrt(2.0) - 1.0)


def servo_response(s, bandwidth_hz: float):
    """L(s) = w0**2/(s + w0)**2 (s in rad/s, complex), dimensionless."""
    w0 = servo_omega(bandwidth_hz)
    return w0 * w0 / (np.asarray(s) + w0) ** 2


def servo_lag_s(frequency_hz, bandwidth_hz: float):
    """The lever's time lag at a sine's frequency, -arg L(i w)/w = 2 atan(w/w0)/w, s."""
    w = 2.0 * math.pi * np.asarray(frequency_hz, dtype=float)
    return 2.0 * np.arctan(w / servo_omega(bandwidth_hz)) / w


def bandwidth_for_lag(lag_s: float, frequency_hz: float) -> float:
    """The f_c whose lag at ``frequency_hz`` is ``lag_s`` (inverse of :func:`servo_lag_s`), Hz."""
    w = 2.0 * math.pi * frequency_hz
    w0 = w / math.tan(w * lag_s / 2.0)
    return w0 * math.sqrt(math.sqrt(2.0) - 1.0) / (2.0 * math.pi)


def check_bandwidth(bandwidth_hz, dt: float, *, argument: str = "lever_bandwidth_hz"):
    """Return the bandwidth as a float (None stays None: the ideal lever), or refuse it.

    Raises
    ------
    ParameterError
        Not a finite number > 0 Hz, or above 1/(10 dt) Hz (naming ``argument``).
    """
    if bandwidth_hz is None:
        return None
    top = 1.0 / (SERVO_STEPS * dt)
    try:
        f = float(bandwidth_hz)
    except (TypeError, ValueError):
        f = math.nan
    if not (math.isfinite(f) and 0.0 < f <= top * (1.0 + 1e-12)):
        raise ParameterError(
            f"{argument} = {bandwidth_hz!r} Hz is out of range at dt = {dt:g} s; allowed: > 0 "
            f"and <= {top:g} Hz (at least {SERVO_STEPS} steps in a period of the bandwidth; a "
            "faster lever rises within a few steps, which the step cannot resolve: leave it "
            "out for the ideal lever)",
            arguments=(argument,))
    return f


def follow_command(x_cmd_m, dt: float, bandwidth_hz) -> np.ndarray:
    """The length the lever reaches at each step under the commanded program, m.

    Parameters
    ----------
    x_cmd_m : array_like
        The command at t_k = k dt, m, taken as linear between steps.
    dt : float
        Timestep, s.
    bandwidth_hz : float or None
        f_c, Hz (checked by :func:`check_bandwidth`); None returns the command
        itself (a copy): the ideal lever.

    Returns
    -------
    numpy.ndarray
        x_seen[k], m: the exact first-order-hold solution of L(s) from rest at
        x_cmd[0].
    """
    from scipy.signal import cont2discrete, lfilter

    x = np.array(x_cmd_m, dtype=float).ravel()
    f = check_bandwidth(bandwidth_hz, dt)
    if f is None or x.size == 0:
        return x
    w0 = servo_omega(f)
    num, den, _ = cont2discrete(([w0 * w0], [1.0, 2.0 * w0, w0 * w0]), dt, method="foh")
    return x[0] + lfilter(np.ravel(num), den, x - x[0])
