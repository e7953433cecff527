"""``rig regress``'s lever cells: the lever engine against its exact discrete map (issue 22).

Beside the loads' twitches (:mod:`rig.workflows.regress`), the matrix runs the
lever: cases (a program on one muscle) x the integrators the lever's map
covers (rig.theory.lever_map: implicitfast, implicit) x a short dt ladder
with the default step. Each cell runs the engine once (rig.engines.lever in
length mode, rig.engines.lever_force in force mode, on MuJoCo) and reports:

* ``max_rel_error_discrete``: engine vs the exact map
  (rig.theory.lever_map.run_lever_map, iterated step by step on the same
  sampled program and stimuli): the larger of max |dF| / max |F_map| and
  max |dx| / max |x_map| (in length mode the second is the tracking of the
  command). Must be <= ``DISCRETE_TOLERANCE`` = 1e-10, as the loads' cells:
  the map is the engine's update in exact form, so only round-off may remain.
  The only figure that fails a cell.
* ``max_rel_error_continuous``: map vs the paper's massless model (Eq. 1)
  with the lever's input imposed: what a user gets. Length mode: the force,
  against rig.theory.lever's closed forms (``force_sine``, ``force_ramp``,
  ``force_imposed`` for the random length), over max |F|. Force mode: the
  length x, over max |x|, against :func:`massless_length` (the same closed
  form, see there). From the map, not the engine, so a MuJoCo upgrade must
  leave it alone (as the loads' figure).
* ``steps_per_s``: the engine's steps per wall-clock second on that cell.

Cases, on plantaris and regress's ``STIFF_FAST`` and ``SLOW_SOFT``; the length
programs are ``rig verify``'s (rig.workflows.verify.lever_programs):

* ``lever sine``: x = 1 mm sin(2 pi 25 Hz t), lengthening first, 2 cycles,
  three 250 Hz pulses 4 ms into each;
* ``lever ramp``: x = -50 mm/s t for 0.1 s, a pulse at 20 ms;
* ``lever random``: verify's seeded multisine (0.5-50 Hz, 0.3 mm rms, 2 s)
  with its Poisson train (20/s, seed 0, independent of the length);
* ``force sine``: F = 0.15 N (1 - cos 2 pi 25 Hz t), the sine's pulses;
* ``force random``: F = 300 N/m times the random length, its Poisson train.

The engine is one seam, :func:`lever_engine_function`: ``fn(case, dt,
integrator) -> result`` with ``force_N``, ``x_m``, ``stimulus_counts`` and
``masses``; ``"mujoco"`` is the rig's lever engine.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from rig.engines.lever import run_length_program
from rig.engines.lever_force import run_force_program
from rig.errors import DivergenceError, ParameterError
from rig.model.builder import DEFAULT_DT, check_integrator
from rig.model.params import Muscle, preset
from rig.model.stimulus import StimulusTrain, stimulus_counts
from rig.theory.lever import force_imposed, force_impulses, force_ramp, force_sine
from rig.theory.lever_map import LEVER_MAP_INTEGRATORS, force_map, length_map, run_lever_map
from rig.workflows.regress_results import (
    DISCRETE_TOLERANCE,
    SLOW_SOFT,
    STIFF_FAST,
    json_float,
)
from rig.workflows.verify import lever_programs

#: Integrators of the lever cells: every one the lever's map covers.
LEVER_INTEGRATORS = LEVER_MAP_INTEGRATORS
#: The lever's dt ladder, s (the default step 2e-5 s among them).
LEVER_FULL_DTS = (1e-4, 5e-5, DEFAULT_DT, 1e-5)
#: The quick set's step, s: the default one.
LEVER_QUICK_DTS = (DEFAULT_DT,)
#: Poisson rate (impulses/s) and seed of the random cases (rig verify's defaults).
LEVER_RATE_HZ, LEVER_SEED = 20.0, 0
#: Force-mode commands from the length programs: N per m of the random length.
FORCE_PER_LENGTH_N_PER_M = 300.0
#: The force sine: F = FORCE_SINE_N (1 - cos 2 pi f t), N, f the length sine's.
FORCE_SINE_N = 0.15

SINE_AMPLITUDE_M, SINE_FREQUENCY_HZ = 1e-3, 25.0     # verify's "lever sine"
RAMP_VELOCITY_M_PER_S = -0.05                        # verify's "lever ramp"

LeverEngineFn = Callable[["LeverRegressCase", float, str], object]


@dataclass(frozen=True, eq=False)
class LeverRegressCase:
    """One lever program on one muscle.

    Attributes
    ----------
    name : str
        ``"<muscle> <program>"``, e.g. ``"plantaris lever sine"``.
    muscle : Muscle
        Parameters (SI; the linear model).
    mode : {"length", "force"}
        The lever's mode.
    program : str
        The program in words (mm, mm/s, N, Hz).
    command : callable
        x(t) in m (length mode) or F(t) in N (force mode), t in s, vectorised.
    duration_s : float
        Record length, s.
    stimulus_times_s : tuple of float
        Stimuli, s.
    reference : callable
        ``reference(muscle, t, command_samples, stimulus_times_s)``: the
        massless model's channel (force in length mode, length in force mode).
    """

    name: str
    muscle: Muscle
    mode: str
    program: str
    command: Callable
    duration_s: float
    stimulus_times_s: tuple
    reference: Callable


def massless_length(muscle: Muscle, t, force_N, stimulus_times_s=()) -> np.ndarray:
    """The whole-muscle length under an imposed force, massless lever (Eq. 1), m.

    With F given, Eq. (1) kp x1 + B x1' + A = ki x2 = F is first order in x1,
    B x1' + kp x1 = F - A, and x = x1 + F/ki. That is Eq. (1) with a length
    imposed on an auxiliary muscle ki', kp' (ki' + kp' = kp, the same B, C,
    beta: rate kp/B) driven by the "length" F: rig.theory.lever.force_imposed
    gives ki'(F - (ki'/B) y) with y' = -(kp/B) y + F, i.e. B x1_F = y, and
    force_impulses gives -ki' x1_u for the stimuli (B x1_u' + kp x1_u = -A).
    Exact for F linear between the samples ``t`` (s, strictly increasing); the
    muscle rests before t[0].
    """
    if not muscle.kp > 0:
        raise ParameterError(f"muscle.kp = {muscle.kp!r} N/m: under an imposed force the "
                             "massless model needs kp > 0 (else x1 integrates F - A without "
                             "bound); allowed: kp > 0 N/m", arguments=("muscle",))
    half = 0.5 * muscle.kp                            # ki' = kp' = kp/2
    aux = Muscle(ki=half, kp=half, B=muscle.B, C=muscle.C, beta=muscle.beta)
    F = np.asarray(force_N, dtype=float)
    x1 = (half * F - force_imposed(aux, t, F)) / half**2
    if np.size(stimulus_times_s):
        x1 = x1 - force_impulses(aux, stimulus_times_s, t) / half
    return x1 + F / muscle.ki


def _programs() -> dict:
    """Verify's length programs by name: (text, x(t), duration s, stimulus times s)."""
    return {name: (text, x, dur, tuple(stim))
            for name, text, x, dur, stim in lever_programs(LEVER_RATE_HZ, LEVER_SEED)}


def lever_regress_cases(quick: bool = False) -> list[LeverRegressCase]:
    """The lever cases of the full (or quick) matrix (module docstring).

    Full: the five programs on plantaris, ``STIFF_FAST`` and ``SLOW_SOFT``.
    Quick: the five on plantaris and ``STIFF_FAST``.
    """
    progs = _programs()
    sine_text, sine, sine_s, pulses = progs["lever sine"]
    ramp_text, ramp, ramp_s, ramp_stim = progs["lever ramp"]
    rand_text, rand, rand_s, train = progs["lever random"]
    w = 2.0 * math.pi * SINE_FREQUENCY_HZ

    def ref_sine(m, t, _x, stim):
        return force_sine(m, SINE_AMPLITUDE_M, SINE_FREQUENCY_HZ, t, stimulus_times_s=stim)

    def ref_ramp(m, t, _x, stim):
        return force_ramp(m, RAMP_VELOCITY_M_PER_S, t, stimulus_times_s=stim)

    def ref_random(m, t, x, stim):
        return force_imposed(m, t, x, stim)

    def f_sine(t):
        return FORCE_SINE_N * (1.0 - np.cos(w * np.asarray(t, dtype=float)))

    def f_random(t):
        return FORCE_PER_LENGTH_N_PER_M * rand(t)

    programs = [
        ("lever sine", "length", sine_text, sine, sine_s, pulses, ref_sine),
        ("lever ramp", "length", ramp_text, ramp, ramp_s, ramp_stim, ref_ramp),
        ("lever random", "length", rand_text, rand, rand_s, train, ref_random),
        ("force sine", "force", f"F = {FORCE_SINE_N:g} N (1 - cos 2 pi "
         f"{SINE_FREQUENCY_HZ:g} Hz t), 2 cycles, the sine's pulses", f_sine, sine_s, pulses,
         massless_length),
        ("force random", "force", f"F = {FORCE_PER_LENGTH_N_PER_M:g} N/m x the random "
         f"length; {rand_text.split('; ')[-1]}", f_random, rand_s, train, massless_length),
    ]
    muscles = [("plantaris", preset("plantaris")), ("stiff fast", STIFF_FAST)]
    if not quick:
        muscles.append(("slow soft", SLOW_SOFT))
    return [LeverRegressCase(name=f"{mname} {p}", muscle=mu, mode=mode, program=text,
                             command=cmd, duration_s=dur, stimulus_times_s=stim, reference=ref)
            for mname, mu in muscles for p, mode, text, cmd, dur, stim, ref in programs]


# --------------------------------------------------------------------------- results

@dataclass(frozen=True, eq=False)
class LeverCellResult:
    """One (lever case, integrator, dt) cell; errors are fractions of the channel's peak.

    ``skipped`` is always None (a lever cell always runs: its node mass alters
    no load); ``note`` (not in the JSON) says why a cell failed.
    """

    case: str
    muscle: Muscle
    mode: str
    program: str
    integrator: str
    dt_s: float
    duration_s: float
    n_steps: int
    n_stimuli: int
    node_mass_m1_kg: float | None = None
    node_mass_m2_kg: float | None = None
    max_rel_error_discrete: float | None = None
    max_rel_error_continuous: float | None = None
    steps_per_s: float | None = None
    passed: bool = False
    skipped: str | None = None
    note: str = ""

    def to_dict(self) -> dict:
        """The cell's JSON object (SI)."""
        return {"case": self.case, "mode": self.mode, "program": self.program,
                "muscle_si": self.muscle.to_si(), "integrator": self.integrator,
                "dt_s": self.dt_s, "duration_s": self.duration_s, "n_steps": self.n_steps,
                "n_stimuli": self.n_stimuli, "node_mass_m1_kg": json_float(self.node_mass_m1_kg),
                "node_mass_m2_kg": json_float(self.node_mass_m2_kg),
                "max_rel_error_discrete": json_float(self.max_rel_error_discrete),
                "max_rel_error_continuous": json_float(self.max_rel_error_continuous),
                "steps_per_s": json_float(self.steps_per_s), "passed": self.passed,
                "skipped": self.skipped}


# --------------------------------------------------------------------------- engine seam

def lever_engine_function(engine: str | LeverEngineFn = "mujoco") -> tuple[str, LeverEngineFn]:
    """The lever's engine seam: ``(name, fn)``, ``fn(case, dt, integrator) -> result``.

    The result has ``force_N``, ``x_m``, ``stimulus_counts`` (one row per step)
    and ``masses`` (m1, m2; m2 nan in length mode), as rig.engines.lever's and
    rig.engines.lever_force's results. ``"mujoco"`` is the only named engine
    (the lever runs on MuJoCo); a callable is used as it is.
    """
    if callable(engine):
        return getattr(engine, "__name__", "custom"), engine
    if engine != "mujoco":
        raise ParameterError(f"lever_engine = {engine!r} is not a lever engine; allowed: "
                             "'mujoco' or a callable (case, dt, integrator) -> result",
                             arguments=("lever_engine",))
    return engine, run_lever_case


def run_lever_case(case: LeverRegressCase, dt: float, integrator: str):
    """One lever case on MuJoCo: rig.engines.lever (length) or rig.engines.lever_force."""
    if case.mode == "length":
        return run_length_program(case.muscle, case.command, case.stimulus_times_s, dt,
                                  case.duration_s, integrator)
    return run_force_program(case.muscle, case.command, case.stimulus_times_s, dt,
                             case.duration_s, None, integrator)


# --------------------------------------------------------------------------- a cell

def _rel(a: np.ndarray, b: np.ndarray) -> float:
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


def _mass(v) -> float | None:
    return None if v is None or not math.isfinite(float(v)) else float(v)


def lever_cell(case: LeverRegressCase, integrator: str, dt: float,
               engine: LeverEngineFn = run_lever_case) -> LeverCellResult:
    """Run one cell and hold the engine to the exact map (module docstring)."""
    n = max(1, int(round(case.duration_s / dt)))
    t = np.arange(n) * dt
    w = np.asarray(case.command(t), dtype=float)
    idx = StimulusTrain(np.asarray(case.stimulus_times_s, dtype=float), n * dt).step_indices(dt)
    counts = stimulus_counts(idx, 0, n)
    lmap = (length_map(case.muscle, dt, integrator) if case.mode == "length"
            else force_map(case.muscle, dt, integrator))
    rec = run_lever_map(lmap, w, counts)
    on_steps = idx[idx < n] * dt
    if case.mode == "length":
        e_cont = _rel(rec.force_N, case.reference(case.muscle, t, w, on_steps))
    else:
        e_cont = _rel(rec.x_m, case.reference(case.muscle, t, w, on_steps))
    common = dict(case=case.name, muscle=case.muscle, mode=case.mode, program=case.program,
                  integrator=integrator, dt_s=dt, duration_s=case.duration_s, n_steps=n,
                  n_stimuli=int(counts.sum()), max_rel_error_continuous=e_cont)
    t0 = time.perf_counter()
    try:
        res = engine(case, dt, integrator)
    except DivergenceError as exc:
        return LeverCellResult(**common, note=f"engine: {exc}")
    wall = time.perf_counter() - t0
    masses = getattr(res, "masses", None)
    common.update(node_mass_m1_kg=_mass(getattr(masses, "m1", None)),
                  node_mass_m2_kg=_mass(getattr(masses, "m2", None)),
                  steps_per_s=n / wall if wall > 0 else None)
    F, x = np.asarray(res.force_N), np.asarray(res.x_m)
    if F.shape != (n,) or x.shape != (n,):
        return LeverCellResult(**common, note=f"engine logged {F.size} rows, the map {n}")
    if not np.array_equal(np.asarray(res.stimulus_counts), counts):
        return LeverCellResult(**common, note="engine put the stimuli on other steps than "
                                              "the map")
    e_disc = max(_rel(F, rec.force_N), _rel(x, rec.x_m))
    ok = math.isfinite(e_disc) and e_disc <= DISCRETE_TOLERANCE
    note = "" if ok else (f"engine vs exact map {e_disc:.3g} of the peak > "
                          f"{DISCRETE_TOLERANCE:g}" if math.isfinite(e_disc)
                          else "non-finite engine or map output")
    return LeverCellResult(**common, max_rel_error_discrete=e_disc, passed=ok, note=note)


def run_lever_cells(cases: Sequence[LeverRegressCase], integrators: Sequence[str],
                    dts: Sequence[float], engine: str | LeverEngineFn = "mujoco",
                    progress: Callable[[int], None] | None = None) -> list[LeverCellResult]:
    """Every (case, integrator, dt) cell, in that order.

    Parameters
    ----------
    cases : sequence of LeverRegressCase
        See :func:`lever_regress_cases`.
    integrators : sequence of str
        Each one of ``LEVER_INTEGRATORS``.
    dts : sequence of float
        Timesteps, s.
    engine : str or callable
        See :func:`lever_engine_function`.
    progress : callable, optional
        ``progress(cells_done)`` after each cell.
    """
    for integ in integrators:
        check_integrator(integ, allowed=LEVER_INTEGRATORS)
    _, fn = lever_engine_function(engine)
    out = []
    for case in cases:
        for integ in integrators:
            for dt in dts:
                out.append(lever_cell(case, integ, float(dt), fn))
                if progress is not None:
                    progress(len(out))
    return out
