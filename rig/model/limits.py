"""What a run can do, checked before it starts: engine limits and memory.

MuJoCo flags an acceleration, velocity or position above ``MJ_MAXVAL`` (1e10
in its units) as "Nan, Inf or huge value ... The simulation is unstable" and
stops integrating that condition. In this model the largest acceleration
is the explicit one of the contractile node at a stimulus: the force C*n (n
stimuli in one step) acts on the node mass m1 = (ki + kp)*dt**2 (rig.model.builder),
so qacc ~ C*n / ((ki + kp)*dt**2); springs and dashpot are nearly balanced at
that instant. A run whose qacc would come within a factor of 2 of MJ_MAXVAL
is refused, as is a node mass below MuJoCo's mjMINVAL (1e-15 kg) and a load
mass that the load node's own mass would alter by more than 1 %.

Sizes: a run keeps every logged sample (block means) in memory; its needs are
estimated from the record length before any allocation and compared with
the memory the machine has available.
"""

from __future__ import annotations

import math
import os

from rig.errors import ParameterError
from rig.model.params import Load, Muscle

#: MuJoCo's bound on accelerations (mjMAXVAL), in m/s**2 here.
MJ_MAXVAL = 1e10
#: Margin below MJ_MAXVAL: the balance of the other forces at a stimulus is not exact.
ACCEL_MARGIN = 2.0
#: MuJoCo's smallest body mass (mjMINVAL), kg.
MJ_MINVAL = 1e-15
#: A node mass may alter a load mass 0 < M by at most this fraction (issue 8).
MAX_LOAD_MASS_CHANGE = 0.01
#: Memory per logged sample, bytes: 3 engine logs + 6 recording columns + counts,
#: the analysis' FFT work arrays and the JSON lists (measured peak ~250 B; margin 1.6).
BYTES_PER_SAMPLE = 400
#: Memory per stimulus, bytes (times, indices, spectra of the train).
BYTES_PER_STIMULUS = 64
#: Fraction of the available memory a run may plan to use.
MEMORY_FRACTION = 0.7

#: How messages name the quantities: the Python arguments (the CLI writes its flags,
#: rig.cli.messages).
DEFAULT_NAMES = {"dt": "dt", "C": "C", "M": "M", "duration": "duration_s"}


def available_memory_bytes() -> int:
    """Memory available to a new run, bytes (MemAvailable of /proc/meminfo, else 8 GiB)."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return 8 << 30


def _fmt_g(v: float) -> str:
    return f"{v:.3g}"


def check_engine_limits(muscle: Muscle, load: Load, dt: float, *, max_stimuli_per_step: int = 1,
                        node_mass_m1: float | None = None, node_mass_m2: float | None = None,
                        names: dict | None = None, integrator: str = "implicitfast") -> None:
    """Refuse settings the engine cannot integrate meaningfully (ParameterError).

    Parameters
    ----------
    muscle, load : Muscle, Load
        SI.
    dt : float
        Timestep, s.
    max_stimuli_per_step : int
        Most stimuli that fall on one step (1 for a twitch).
    node_mass_m1, node_mass_m2 : float, optional
        Node masses, kg (default: :func:`rig.model.builder.node_masses`).
    names : dict, optional
        How to name dt, C and M in messages (the CLI passes ``--dt`` ...).
    """
    from rig.model import units
    from rig.model.builder import node_masses
    n = {**DEFAULT_NAMES, **(names or {})}
    masses = node_masses(muscle, load, dt, integrator)
    m1 = masses.m1 if node_mass_m1 is None else node_mass_m1
    k1 = muscle.ki + muscle.kp
    if m1 < MJ_MINVAL * 10:
        dt_min = math.sqrt(MJ_MINVAL * 10 / k1) if node_mass_m1 is None else float("nan")
        raise ParameterError(
            f"{n['dt']} = {dt:g} s is too small: the contractile node's mass (ki+kp)*dt^2 = "
            f"{m1:.3g} kg is below what MuJoCo accepts (1e-15 kg, with a margin of 10); "
            f"allowed: {n['dt']} >= {_fmt_g(dt_min)} s", arguments=(n["dt"],))
    qacc = muscle.C * max(1, int(max_stimuli_per_step)) / m1
    limit = MJ_MAXVAL / ACCEL_MARGIN
    if qacc > limit:
        dt_min = math.sqrt(muscle.C * max(1, int(max_stimuli_per_step)) / (limit * k1))
        c_max = units.force_from_si(limit * m1 / max(1, int(max_stimuli_per_step)))
        raise ParameterError(
            f"{n['dt']} = {dt:g} s with {n['C']} = {units.force_from_si(muscle.C):.4g} g: a "
            f"stimulus would accelerate the contractile node (mass (ki+kp)*dt^2 = {m1:.3g} kg) "
            f"at {qacc:.3g} m/s^2, beyond what MuJoCo integrates (1e10, with a margin of 2); "
            f"allowed: {n['dt']} >= {_fmt_g(dt_min)} s, or {n['C']} <= {_fmt_g(c_max)} g",
            arguments=(n["dt"], n["C"]))
    if not load.is_isometric and load.M > 0:
        m2_node = masses.m2 if node_mass_m2 is None else node_mass_m2
        if m2_node > (1 + MAX_LOAD_MASS_CHANGE) * load.M:
            dt_max = math.sqrt((1 + MAX_LOAD_MASS_CHANGE) * load.M / (muscle.ki + load.ke))
            m_min = units.mass_from_si(m2_node / (1 + MAX_LOAD_MASS_CHANGE))
            raise ParameterError(
                f"{n['M']} = {units.mass_from_si(load.M):.4g} g at {n['dt']} = {dt:g} s: the "
                f"load node's own mass (ki+ke)*dt^2 = {units.mass_from_si(m2_node):.3g} g would "
                f"alter the load mass by more than 1 %; allowed: {n['dt']} <= "
                f"{_fmt_g(dt_max)} s, or {n['M']} 0 (elastic) or >= {_fmt_g(m_min)} g",
                arguments=(n["dt"], n["M"]))


def estimate_memory_bytes(duration_s: float, dt: float, *, average_steps: int = 1,
                          rate_hz: float = 0.0, n_conditions: int = 1) -> float:
    """Bytes a run of ``n_conditions`` records of ``duration_s`` needs (an estimate)."""
    samples = duration_s / (dt * max(1, average_steps))
    stimuli = max(rate_hz, 0.0) * duration_s
    return n_conditions * (samples * BYTES_PER_SAMPLE + stimuli * BYTES_PER_STIMULUS)


def check_run_size(duration_s: float, dt: float, *, average_steps: int = 1, rate_hz: float = 0.0,
                   n_conditions: int = 1, names: dict | None = None) -> float:
    """Refuse a run whose memory would exceed what the machine has (ParameterError).

    Returns the estimate, bytes.
    """
    n = {**DEFAULT_NAMES, **(names or {})}
    need = estimate_memory_bytes(duration_s, dt, average_steps=average_steps, rate_hz=rate_hz,
                                 n_conditions=n_conditions)
    have = available_memory_bytes() * MEMORY_FRACTION
    if not math.isfinite(need) or need > have:
        per_s = need / duration_s if duration_s > 0 and math.isfinite(need) else float("nan")
        longest = have / per_s if per_s == per_s and per_s > 0 else float("nan")
        raise ParameterError(
            f"{n['duration']} = {duration_s:g} s needs about {need / 2**30:.3g} GiB of memory "
            f"({n_conditions} record(s) logged every {dt * max(1, average_steps):g} s), more than "
            f"the {have / 2**30:.3g} GiB this machine can give a run; allowed: "
            f"{n['duration']} <= {longest:.4g} s at this step", arguments=(n["duration"],))
    return need


def default_cpu_count() -> int:
    return max(1, os.cpu_count() or 1)
