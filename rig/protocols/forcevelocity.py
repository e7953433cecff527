"""The force-velocity curve on the lever: isovelocity ramps and isotonic quick releases.

Isovelocity (:func:`isovelocity`): during a tetanus from t = 0 (floor(f T)
pulses at k/f, :func:`rig.engines.lever_fv.tetanus_times`), the length program
x = v (t - t_c) (:func:`rig.engines.lever_fv.isovelocity_program`), held at
v (t_a - t_c) from t = 0 to the ramp's start t_a and ramping on to the record's
end, crosses L0 (x = 0) at t_c; the row is the transducer's force at the step
of t_c. Defaults: t_c = 0.9 T (on the step grid), t_a = t_c - 5/alpha_iso
(the ramp's own transient, e^(-alpha tau), down to e^-5 at the crossing),
on the step grid (so that the sampled program is exactly the ramp, kink included).
It runs on the lever's length mode (:mod:`rig.protocols.lever_run`, the
variants included).

The law of the curve (Eq. 1 with x imposed, rig.theory.lever):

* linear muscle: F(v) = F_tet(t_c) + S v exactly, a straight line: F_tet the
  isometric tetanus at t_c (Hu's impulse responses, ``force_impulses``) and S
  the closed-form force of this program at unit velocity without stimuli
  (``force_imposed``), which tends to the series dashpot B (ki/(ki + kp))^2 for
  a long ramp (``force_ramp``);
* ``fv_vmax``: the active force C a (1 - u/vmax), u = -x1' the shortening
  speed, adds the dashpot C a/vmax to B while u < vmax (affine in v again,
  steeper, with a the activation at the crossing), and no active force at all
  beyond vmax (u >= vmax is refused after the run, Nonlinearity.check_ranges).

Isotonic (:func:`isotonic`): the isometric tetanus, then at ``release_time_s``
the force clamp (:func:`rig.engines.lever_fv.run_isotonic`, the rollout split
at the release; the command ramps over 6 steps; fv_vmax and act_max run there
too, the other variants are refused). The row's velocity is the
one after the series spring's recoil as docs/lever.md defines it
(:func:`rig.engines.lever_fv.recoil_velocity`: the mean dx/dt from 1 ms to
1 ms + one stimulus period after the release). For the linear muscle it is
affine in the clamp (B x1' + kp x1 = F_c - C a: the dashpot's line); with
``fv_vmax`` it bends, and a Hill hyperbola is fitted (:mod:`rig.protocols.hill`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from rig.engines.lever import step_count
from rig.engines.lever_fv import (
    check_isotonic_variants,
    isovelocity_program,
    run_isotonic,
    tetanus_times,
)
from rig.errors import ParameterError, check_range
from rig.model.builder import DEFAULT_DT, check_dt
from rig.model.nonlinearity import Nonlinearity
from rig.model.params import Muscle
from rig.protocols.fv_checks import checked_muscle, checked_tetanus, increasing_list
from rig.protocols.hill import Hill, fit_hill
from rig.protocols.lab_units import mm, mN
from rig.protocols.lever_run import check_variants, run_lever
from rig.protocols.lever_servo import check_bandwidth, follow_command
from rig.theory.closed_form import alpha_isometric
from rig.theory.lever import force_imposed, force_impulses

__all__ = ["IsovelocityResult", "IsotonicResult", "isovelocity", "isotonic"]

#: The default ramp starts this many isometric time constants (1/alpha_iso) before L0.
RAMP_TIME_CONSTANTS = 5.0
#: The default crossing, as a fraction of the train's duration (inside the plateau).
CROSSING_FRACTION = 0.9


# --------------------------------------------------------------------------- isovelocity

@dataclass(frozen=True, eq=False)
class IsovelocityResult:
    """The force at L0 against the ramp's velocity (SI; the JSON in mm, mN).

    Attributes
    ----------
    velocities_m_per_s, force_N : numpy.ndarray
        One row per ramp (m/s, shortening < 0; N at the crossing).
    reference_force_N : numpy.ndarray or None
        The linear muscle's exact force at the crossing (None with variants), N.
    slope_N_per_m_per_s, intercept_N : float or None
        The linear muscle's line F = intercept + slope v from the closed form
        (module docstring), N*s/m and N (None with variants).
    fitted_slope_N_per_m_per_s, fitted_intercept_N : float
        Least-squares line through the rows (nan for one row).
    crossing_time_s, ramp_start_s, rate_hz, train_duration_s, dt : float
    runs : tuple of LengthProgramResult
    nonlinearity : Nonlinearity
    muscle : Muscle
        The parameters the ramps ran with (SI).
    lever_bandwidth_hz : float or None
        The lever's servo bandwidth, Hz (None: the ideal lever).
    """

    velocities_m_per_s: np.ndarray
    force_N: np.ndarray
    reference_force_N: np.ndarray | None
    slope_N_per_m_per_s: float | None
    intercept_N: float | None
    fitted_slope_N_per_m_per_s: float
    fitted_intercept_N: float
    crossing_time_s: float
    ramp_start_s: float
    rate_hz: float
    train_duration_s: float
    dt: float
    runs: tuple
    nonlinearity: Nonlinearity
    muscle: Muscle
    lever_bandwidth_hz: float | None = None

    @cached_property
    def recordings(self) -> tuple:
        """One :class:`rig.io.recording.Recording` per ramp (:mod:`rig.protocols.recordings`)."""
        from rig.protocols.recordings import ramp_recordings
        return ramp_recordings(self)

    @property
    def law(self) -> str:
        """Which force-velocity law the model obeys here (module docstring)."""
        if math.isfinite(self.nonlinearity.fv_vmax):
            return ("affine (fv_vmax): active force C a (1 - u/vmax), the dashpot B + C a/vmax "
                    "while the shortening speed u < vmax")
        if self.nonlinearity.is_linear:
            return "straight line (the linear dashpot): F = F_tetanus(t_c) + S v, S from Eq. (1)"
        return "the variants' (no closed form)"

    def to_dict(self) -> dict:
        """JSON-ready: ``rows`` of ``{velocity_mm_per_s, force_mN}``, the law, the reference."""
        fit_slope = self.fitted_slope_N_per_m_per_s
        out = {"protocol": "isovelocity", "rate_hz": self.rate_hz,
               "train_duration_s": self.train_duration_s, "dt_s": self.dt,
               "crossing_time_s": self.crossing_time_s, "ramp_start_s": self.ramp_start_s,
               "rows": [{"velocity_mm_per_s": mm(v), "force_mN": mN(F)}
                        for v, F in zip(self.velocities_m_per_s, self.force_N)],
               "law": self.law,
               # N/(m/s) -> mN/(mm/s): x 1e3 / 1e3 = 1
               "fitted_line": {"slope_mN_per_mm_per_s": float(fit_slope),
                               "intercept_mN": mN(self.fitted_intercept_N)},
               "nonlinearity": self.nonlinearity.to_dict(), "reference": None}
        if self.lever_bandwidth_hz is not None:
            out["lever_bandwidth_hz"] = self.lever_bandwidth_hz
        if self.reference_force_N is not None:
            scale = float(np.max(np.abs(self.reference_force_N)))
            diff = float(np.max(np.abs(self.force_N - self.reference_force_N)))
            out["reference"] = {
                "what": "the linear muscle's exact force at L0 (rig.theory.lever.force_imposed "
                        "+ force_impulses)",
                "slope_mN_per_mm_per_s": float(self.slope_N_per_m_per_s),
                "intercept_mN": mN(self.intercept_N),
                "rows": [{"velocity_mm_per_s": mm(v), "force_mN": mN(F)}
                         for v, F in zip(self.velocities_m_per_s, self.reference_force_N)],
                "max_rel_difference": diff / scale if scale > 0 else 0.0}
        return out

    def __repr__(self) -> str:
        v = 1e3 * np.asarray(self.velocities_m_per_s, dtype=float)
        F = 1e3 * np.asarray(self.force_N, dtype=float)
        return (f"<IsovelocityResult {v.size} ramps, {v.min():g} to {v.max():g} mm/s, through "
                f"L0 at {self.crossing_time_s:.4g} s of a {self.rate_hz:g} Hz tetanus\n force "
                f"at L0 {F.min():.5g}-{F.max():.5g} mN>")

    def plot(self, ax=None):
        """Force at L0 against velocity, with the law's line; returns the axes."""
        from rig.protocols.fv_drawing import draw_isovelocity
        return draw_isovelocity(self, ax)


def isovelocity(muscle: Muscle, *, velocities_m_per_s, rate_hz: float, train_duration_s: float,
                crossing_time_s: float | None = None, ramp_start_s: float | None = None,
                dt: float = DEFAULT_DT, integrator: str = "implicitfast",
                nonlinearity: Nonlinearity | None = None,
                lever_bandwidth_hz: float | None = None) -> IsovelocityResult:
    """Constant-velocity ramps through L0 during a tetanus: the force-velocity curve.

    Parameters
    ----------
    muscle : Muscle
        Parameters (SI).
    velocities_m_per_s : sequence of float
        Ramp velocities, m/s (shortening < 0), non-empty and strictly increasing.
    rate_hz, train_duration_s : float
        The tetanus from t = 0: Hz (> 0, <= 1/dt), s.
    crossing_time_s : float, optional
        t_c, s, on the step grid (default 0.9 T rounded to a step).
    ramp_start_s : float, optional
        t_a < t_c, s (default max(0, t_c - 5/alpha_iso) on the step grid; off the
        grid the closed-form reference, which holds x linear between samples,
        is off by the kink's sample).
    dt : float
        Timestep, s.
    integrator : {"implicitfast", "implicit"}
    nonlinearity : Nonlinearity, optional
        The muscle's variants (friction refused); then no closed-form reference.
    lever_bandwidth_hz : float, optional
        The lever's servo bandwidth f_c, Hz (0 < f_c <= 1/(10 dt);
        :mod:`rig.protocols.lever_servo`); default None, the ideal lever. The
        force is still read at t_c, where the lagging lever is 0.205 v / f_c
        short of L0; the reference is the closed form on the servo's length.

    Returns
    -------
    IsovelocityResult

    Raises
    ------
    ParameterError
        Before work: bad lists, rates, times; ramps beyond the lever's range or
        taking a variant's polynomial past its sign-preserving range.
    """
    nl = checked_muscle(muscle, nonlinearity)
    dt = check_dt(dt)
    bw = check_bandwidth(lever_bandwidth_hz, dt)
    f, T = checked_tetanus(rate_hz, train_duration_s, dt)
    v = increasing_list("velocities_m_per_s", velocities_m_per_s, "m/s")
    tc = (round(CROSSING_FRACTION * T / dt) * dt if crossing_time_s is None
          else check_range("crossing_time_s", crossing_time_s, "s"))
    if abs(tc / dt - round(tc / dt)) > 1e-6 or round(tc / dt) < 1:
        raise ParameterError(f"crossing_time_s = {tc:g} s is not on the step grid (dt = {dt:g} "
                             "s); allowed: a whole number (>= 1) of steps",
                             arguments=("crossing_time_s",))
    ta = (max(0.0, round((tc - RAMP_TIME_CONSTANTS / alpha_isometric(muscle)) / dt) * dt)
          if ramp_start_s is None
          else check_range("ramp_start_s", ramp_start_s, "s", low_inclusive=True))
    if not ta < tc:
        raise ParameterError(f"ramp_start_s = {ta:g} s is out of range; allowed: 0 <= "
                             f"ramp_start_s < crossing_time_s = {tc:g} s",
                             arguments=("ramp_start_s",))
    total = tc + 0.01
    n = step_count(total, dt)
    t = np.arange(n) * dt
    stim = tetanus_times(f, T)
    stim = stim[stim < n * dt]
    programs = []
    for vel in v:
        try:
            prog = isovelocity_program(vel, tc, ta, total)
        except ParameterError as exc:
            raise ParameterError(str(exc), arguments=("velocities_m_per_s",)) from None
        programs.append(prog(t))
    variants = None
    for vel, x in zip(v, programs):
        variants = check_variants(muscle, nonlinearity, x, stim, dt, program=(
            ("velocities_m_per_s",), f"velocities_m_per_s = {vel:g} m/s"),
            lever_bandwidth_hz=bw)
    k = int(round(tc / dt))
    runs = tuple(run_lever(muscle, x, stim, dt=dt, integrator=integrator, nonlinearity=variants,
                           lever_bandwidth_hz=bw) for x in programs)
    force = np.array([r.force_N[k] for r in runs])
    ref = slope = icpt = None
    if variants is None:
        icpt = float(force_impulses(muscle, stim, t[k:k + 1])[0])
        unit = np.clip(t[:k + 1], ta, total) - tc        # the program at v = 1 m/s, m
        unit = follow_command(unit, dt, bw)               # the lever's servo is linear
        slope = float(force_imposed(muscle, t[:k + 1], unit)[-1])
        ref = icpt + slope * v
    fs, fi = (np.polyfit(v, force, 1) if v.size > 1 else (math.nan, math.nan))
    return IsovelocityResult(velocities_m_per_s=v, force_N=force, reference_force_N=ref,
                             slope_N_per_m_per_s=slope, intercept_N=icpt,
                             fitted_slope_N_per_m_per_s=float(fs), fitted_intercept_N=float(fi),
                             crossing_time_s=tc, ramp_start_s=ta, rate_hz=f,
                             train_duration_s=T, dt=dt, runs=runs, nonlinearity=nl,
                             muscle=muscle, lever_bandwidth_hz=bw)


# --------------------------------------------------------------------------- isotonic

@dataclass(frozen=True, eq=False)
class IsotonicResult:
    """Velocity after the recoil against the clamp force (SI; the JSON in mm, mN).

    Attributes
    ----------
    force_N, velocity_m_per_s : numpy.ndarray
        One row per clamp, increasing force (N; m/s, shortening < 0).
    force_at_release_N : float
        The isometric force at the release F0 (the first run's), N.
    hill : Hill or None
        The hyperbola (F + a)(u + b) = (F0 + a) b, u = -v (:mod:`rig.protocols.hill`).
    hill_reason : str or None
        Why there is none.
    rate_hz, train_duration_s, release_time_s, dt : float
    velocity_window_s : (float, float)
    runs : tuple of rig.engines.lever_fv.IsotonicResult
    nonlinearity : Nonlinearity
    muscle : Muscle
        The parameters the releases ran with (SI).
    """

    force_N: np.ndarray
    velocity_m_per_s: np.ndarray
    force_at_release_N: float
    hill: Hill | None
    hill_reason: str | None
    rate_hz: float
    train_duration_s: float
    release_time_s: float
    dt: float
    velocity_window_s: tuple
    runs: tuple
    nonlinearity: Nonlinearity
    muscle: Muscle

    @cached_property
    def recordings(self) -> tuple:
        """One :class:`rig.io.recording.Recording` per clamp (:mod:`rig.protocols.recordings`)."""
        from rig.protocols.recordings import clamp_recordings
        return clamp_recordings(self)

    def to_dict(self) -> dict:
        """JSON-ready: ``rows`` of ``{force_mN, velocity_mm_per_s}`` and the ``hill`` fit."""
        return {"protocol": "isotonic", "rate_hz": self.rate_hz,
                "train_duration_s": self.train_duration_s,
                "release_time_s": self.release_time_s, "dt_s": self.dt,
                "force_at_release_mN": mN(self.force_at_release_N),
                "velocity": "mean dx/dt over the window after the series spring's recoil "
                            "(docs/lever.md)",
                "velocity_window_s": [float(w) for w in self.velocity_window_s],
                "rows": [{"force_mN": mN(F), "velocity_mm_per_s": mm(u)}
                         for F, u in zip(self.force_N, self.velocity_m_per_s)],
                "hill": None if self.hill is None else self.hill.to_dict(),
                "hill_reason": self.hill_reason,
                "nonlinearity": self.nonlinearity.to_dict()}

    def __repr__(self) -> str:
        F = 1e3 * np.asarray(self.force_N, dtype=float)
        v = 1e3 * np.asarray(self.velocity_m_per_s, dtype=float)
        hill = "Hill fit" if self.hill is not None else f"no Hill fit: {self.hill_reason}"
        return (f"<IsotonicResult {F.size} clamps, {F.min():.5g}-{F.max():.5g} mN, released "
                f"from {1e3 * self.force_at_release_N:.5g} mN at {self.release_time_s:.4g} s\n "
                f"velocity {v.min():.4g} to {v.max():.4g} mm/s; {hill}"[:560] + ">")

    def plot(self, ax=None):
        """Velocity against force with the hyperbola where fitted; returns the axes."""
        from rig.protocols.fv_drawing import draw_isotonic
        return draw_isotonic(self, ax)


def isotonic(muscle: Muscle, *, forces_N=None, fractions=None, rate_hz: float,
             train_duration_s: float, release_time_s: float, dt: float = DEFAULT_DT,
             integrator: str = "implicitfast", lever_inertia_kg: float | None = None,
             velocity_window_s: tuple[float, float] | None = None,
             nonlinearity: Nonlinearity | None = None) -> IsotonicResult:
    """Quick releases from an isometric tetanus to force clamps: the force-velocity curve.

    Parameters
    ----------
    muscle : Muscle
        Parameters (SI).
    forces_N : sequence of float, optional
        Clamps, N, strictly increasing, >= 0 and, for the linear muscle, at most
        its isometric force at the release (closed form, Hu's impulse responses).
    fractions : sequence of float, optional
        Or the clamps as fractions of the force at the release, strictly
        increasing in [0, 1]; exactly one of the two.
    rate_hz, train_duration_s : float
        The tetanus from t = 0 (Hz, s).
    release_time_s : float
        t_r, s (> 0).
    dt, integrator, lever_inertia_kg, velocity_window_s
        As :func:`rig.engines.lever_fv.run_isotonic`.
    nonlinearity : Nonlinearity, optional
        fv_vmax and act_max only (the others refused).

    Returns
    -------
    IsotonicResult
    """
    nl = checked_muscle(muscle, nonlinearity)
    variants = check_isotonic_variants(nl)
    dt = check_dt(dt)
    f, T = checked_tetanus(rate_hz, train_duration_s, dt)
    tr = check_range("release_time_s", release_time_s, "s")
    if (forces_N is None) == (fractions is None):
        raise ParameterError("give exactly one of forces_N (N) and fractions (of the force at "
                             "the release)", arguments=("forces_N", "fractions"))
    if forces_N is not None:
        clamps = increasing_list("forces_N", forces_N, "N", low=0.0)
        if variants is None:
            F0 = float(force_impulses(muscle, tetanus_times(f, T), [round(tr / dt) * dt])[0])
            if clamps[-1] > F0 * (1.0 + 1e-9):     # 1e-9: F0's round-off
                raise ParameterError(f"forces_N = {clamps[-1]:g} N is out of range; allowed: "
                                     f"0 <= forces_N <= {F0:.6g} N, the isometric force at "
                                     f"release_time_s = {tr:g} s (a larger clamp lengthens the "
                                     "muscle)", arguments=("forces_N",))
        key = "clamp_force_N"
    else:
        clamps = increasing_list("fractions", fractions, "(of the force at release)", low=0.0,
                                 high=1.0)
        key = "clamp_fraction"
    kw = dict(rate_hz=f, train_duration_s=T, release_time_s=tr, dt=dt,
              lever_inertia_kg=lever_inertia_kg, velocity_window_s=velocity_window_s,
              integrator=integrator, nonlinearity=variants)
    runs = tuple(run_isotonic(muscle, **{key: float(c)}, **kw) for c in clamps)
    force = np.array([r.clamp_force_N for r in runs])
    vel = np.array([r.velocity_m_per_s for r in runs])
    F0 = float(runs[0].force_at_release_N)
    hill, reason = fit_hill(force, vel, F0, nl)
    return IsotonicResult(force_N=force, velocity_m_per_s=vel, force_at_release_N=F0, hill=hill,
                          hill_reason=reason, rate_hz=f, train_duration_s=T,
                          release_time_s=runs[0].release_step * dt, dt=dt,
                          velocity_window_s=runs[0].velocity_window_s, runs=runs,
                          nonlinearity=nl, muscle=muscle)

