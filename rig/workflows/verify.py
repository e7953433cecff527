"""``rig verify``: the engine against the closed form over a matrix of loads.

For each load the rig simulates a twitch and a random-train frequency
response and compares them with Eqs. (7)/(8). Tolerances at the default
settings, each with its reason:

* twitch: max |error| <= 0.5 % of the peak. The integrator (semi-implicit
  Euler) is first order: ~0.13-0.26 % at dt = 2e-5 s, plus the node-mass
  ringing, which is of the same order (see rig.model.builder.node_masses).
* frequency response, 0.5-50 Hz where coherence > 0.99: gain within 1 %,
  phase within 1 deg. A first-order step lags by ~dt (0.36 deg at 50 Hz for
  2e-5 s); Hann-window leakage over 8 s segments biases the gain by < 0.3 %
  near the sharpest resonance of the matrix (1500 g); the coherence gate
  keeps frequencies whose estimate is dominated by leakage out of the test.
* lever cases (:func:`run_lever_cases`): three programs on the lever's
  length mode (rig.engines.lever, on MuJoCo whatever ``engine`` the loads
  use), the force held to the closed form of Eq. (1) with x imposed
  (rig.theory.lever: F = Hx X + Hu U, exact for the program's first-order
  hold on the step grid), the stimuli at the steps the engine put them on:

  - ``lever sine``: x = 1 mm sin(2 pi 25 Hz t), lengthening first, two
    cycles, three 250 Hz pulses 4 ms into each (a work loop's program);
  - ``lever ramp``: x = -50 mm/s t for 0.1 s (5 mm shortening), a pulse at 20 ms;
  - ``lever random``: a multisine of 24 random-phase components, 0.5-50 Hz,
    0.3 mm rms, shifted to start at 0, 2 s, with a Poisson train at the
    loads' rate and seed (independent of the length).

  max |F - F_closed| <= 0.5 % of max |F_closed|, the twitch's tolerance for
  the same reason (first order in dt: ~alpha_iso dt / 2 at most; measured
  0.016-0.032 % for plantaris at 2e-5 s). The error against the lever's
  network with the engine's node mass (rig.theory.lever_network) is reported
  beside it, as the loads report theirs. JSON ``lever_cases``; the report
  passes only when they pass too.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rig.workflows.experiments import (
    BAND_HZ,
    RESPONSE_DURATION_S,
    RESPONSE_RATE_HZ,
    ResponseResult,
    TwitchResult,
    load_label,
    response_condition,
    response_result,
    twitch_condition,
    twitch_result,
)
from rig.model.builder import DEFAULT_DT
from rig.model.params import Load, Muscle, preset
from rig.engines import ProgressFn, simulate
from rig.engines.lever import LengthProgramResult, run_length_program
from rig.model.stimulus import poisson_train
from rig.theory.lever import force_imposed
from rig.theory.lever_network import network_force

TWITCH_TOLERANCE = 0.005      # fraction of the twitch peak
GAIN_TOLERANCE = 0.01         # relative
PHASE_TOLERANCE_DEG = 1.0     # degrees
MIN_COHERENCE = 0.99
#: Lever force, fraction of its peak, the loads' twitch tolerance (first order in dt plus ringing).
LEVER_TOLERANCE = 0.005
#: The random program's length, s.
RANDOM_DURATION_S = 2.0


def verify_loads() -> list[tuple[str, Load]]:
    """The verification matrix (paper units in the names)."""
    L = Load.from_paper_units
    return [
        ("isometric", Load.isometric()),
        ("elastic ke=20", L(ke=20.0)),
        ("elastic ke=66", L(ke=66.0)),
        ("elastic ke=220", L(ke=220.0)),
        ("elastic ke=1000", L(ke=1000.0)),
        ("ke=66 M=40g", L(ke=66.0, M=40.0)),
        ("ke=66 M=300g", L(ke=66.0, M=300.0)),
        ("ke=66 M=1500g", L(ke=66.0, M=1500.0)),
        ("ke=66 M=300g D=1", L(ke=66.0, M=300.0, D=1.0)),
    ]


@dataclass(frozen=True, eq=False)
class CaseResult:
    """One row of the verification table."""

    name: str
    twitch: TwitchResult
    response: ResponseResult

    @property
    def errors(self) -> dict:
        return self.response.errors(BAND_HZ, MIN_COHERENCE)

    @property
    def passed(self) -> bool:
        e = self.errors
        return (self.twitch.max_rel_error <= TWITCH_TOLERANCE and e["n_frequencies"] > 0
                and e["max_gain_rel_error"] <= GAIN_TOLERANCE
                and e["max_phase_error_deg"] <= PHASE_TOLERANCE_DEG)

    def to_dict(self) -> dict:
        e = self.errors
        return {"name": self.name, "load": load_label(self.twitch.recording.load),
                "max_rel_error_twitch": self.twitch.max_rel_error,
                "max_rel_error_twitch_network": self.twitch.max_rel_error_network,
                "max_gain_rel_error": e["max_gain_rel_error"],
                "max_phase_error_deg": e["max_phase_error_deg"],
                "n_frequencies_compared": e["n_frequencies"],
                "passed": self.passed}


@dataclass(frozen=True, eq=False)
class VerifyReport:
    """All cases and the settings they ran with."""

    cases: list
    settings: dict
    lever_cases: list = ()

    @property
    def passed(self) -> bool:
        return all(c.passed for c in self.cases) and all(c.passed for c in self.lever_cases)

    def to_dict(self) -> dict:
        return {"passed": self.passed, "cases": [c.to_dict() for c in self.cases],
                "tolerances": {"twitch_rel_error": TWITCH_TOLERANCE,
                               "gain_rel_error": GAIN_TOLERANCE,
                               "phase_error_deg": PHASE_TOLERANCE_DEG,
                               "min_coherence": MIN_COHERENCE, "band_hz": list(BAND_HZ),
                               "lever_force_rel_error": LEVER_TOLERANCE},
                "settings": self.settings,
                "lever_cases": [c.to_dict() for c in self.lever_cases]}

    def table(self) -> str:
        """Plain-text table of the cases."""
        head = (f"{'case':<20} {'twitch err':>10} {'gain err':>9} {'phase err':>10} "
                f"{'n_f':>5}  result")
        lines = [head, "-" * len(head)]
        for c in self.cases:
            e = c.errors
            g = "-" if e["max_gain_rel_error"] is None else f"{100 * e['max_gain_rel_error']:.3f}%"
            p = "-" if e["max_phase_error_deg"] is None else f"{e['max_phase_error_deg']:.3f}deg"
            lines.append(f"{c.name:<20} {100 * c.twitch.max_rel_error:>9.3f}% {g:>9} {p:>10} "
                         f"{e['n_frequencies']:>5}  {'pass' if c.passed else 'FAIL'}")
        for c in self.lever_cases:
            lines.append(f"{c.name:<20} {100 * c.max_rel_error:>9.3f}% {'-':>9} {'-':>10} "
                         f"{'-':>5}  {'pass' if c.passed else 'FAIL'}")
        lines.append(f"tolerances: twitch {100 * TWITCH_TOLERANCE:g}% of peak; gain "
                     f"{100 * GAIN_TOLERANCE:g}%, phase {PHASE_TOLERANCE_DEG:g} deg in "
                     f"{BAND_HZ[0]:g}-{BAND_HZ[1]:g} Hz where coherence > {MIN_COHERENCE:g}; "
                     f"lever force {100 * LEVER_TOLERANCE:g}% of peak (twitch err column)")
        lines.append("verify: " + ("PASSED" if self.passed else "FAILED"))
        return "\n".join(lines)


def run_verify(muscle: Muscle | None = None, *, dt: float = DEFAULT_DT,
               duration_s: float = RESPONSE_DURATION_S, rate_hz: float = RESPONSE_RATE_HZ,
               seed: int = 0, tail_s: float | None = None, integrator: str = "implicitfast",
               nthread: int | None = None,
               progress: ProgressFn | None = None, engine: str = "mujoco",
               loads: list[tuple[str, Load]] | None = None,
               lever: bool = True) -> VerifyReport:
    """Run the verification matrix (default muscle: plantaris).

    All twitches and random trains are simulated in one parallel batch; with
    ``lever`` the lever cases follow (rig.workflows.verify_lever: MuJoCo's
    length mode at the same dt, integrator, rate and seed, whatever ``engine``).
    """
    muscle = preset("plantaris") if muscle is None else muscle
    loads = verify_loads() if loads is None else loads
    conds = [twitch_condition(muscle, ld, dt=dt, integrator=integrator, name=f"{n} twitch")
             for n, ld in loads]
    conds += [response_condition(muscle, ld, dt=dt, duration_s=duration_s, rate_hz=rate_hz,
                                 seed=seed, tail_s=tail_s, integrator=integrator,
                                 name=f"{n} response")
              for n, ld in loads]
    recs = simulate(conds, nthread=nthread, progress=progress, engine=engine)
    k = len(loads)
    cases = [CaseResult(name=n, twitch=twitch_result(recs[i]), response=response_result(recs[k + i]))
             for i, (n, _) in enumerate(loads)]
    settings = {"muscle_paper_units": muscle.to_paper_units(), "dt_s": dt,
                "duration_s": duration_s, "tail_s": tail_s, "rate_hz": rate_hz, "seed": seed,
                "integrator": integrator, "engine": engine,
                "lever_engine": "mujoco" if lever else None}
    levers = run_lever_cases(muscle, dt=dt, rate_hz=rate_hz, seed=seed,
                             integrator=integrator) if lever else []
    return VerifyReport(cases=cases, settings=settings, lever_cases=levers)


def summary_numbers(report: VerifyReport) -> dict:
    """Worst errors over the matrix (for the README and benchmarks)."""
    d = [c.to_dict() for c in report.cases]
    return {"worst_twitch_rel_error": float(np.max([c["max_rel_error_twitch"] for c in d])),
            "worst_gain_rel_error": float(np.max([c["max_gain_rel_error"] or 0 for c in d])),
            "worst_phase_error_deg": float(np.max([c["max_phase_error_deg"] or 0 for c in d])),
            "worst_lever_force_rel_error": (float(max(c.max_rel_error for c in report.lever_cases))
                                            if report.lever_cases else None)}


# --------------------------------------------------------------------------- lever cases

@dataclass(frozen=True, eq=False)
class LeverCase:
    """One lever row of the verification table.

    Attributes
    ----------
    name : str
        ``"lever sine"``, ``"lever ramp"`` or ``"lever random"``.
    program : str
        The program in words (mm, Hz, mm/s).
    result : LengthProgramResult
        The engine's run.
    max_rel_error : float
        max |F - F_closed| / max |F_closed| (massless closed form).
    max_rel_error_network : float
        The same against the network with the engine's node mass.
    """

    name: str
    program: str
    result: LengthProgramResult
    max_rel_error: float
    max_rel_error_network: float

    @property
    def passed(self) -> bool:
        return bool(self.max_rel_error <= LEVER_TOLERANCE)

    def to_dict(self) -> dict:
        r = self.result
        return {"name": self.name, "program": self.program,
                "n_steps": int(r.time_s.size), "n_stimuli": int(r.stimulus_counts.sum()),
                "max_rel_error_force": self.max_rel_error,
                "max_rel_error_force_network": self.max_rel_error_network,
                "max_tracking_error_m": r.max_tracking_error_m, "passed": self.passed}


def _multisine(seed: int):
    rng = np.random.default_rng([seed, 22])          # not the Poisson train's stream
    freqs = np.geomspace(0.5, 50.0, 24)
    phases = rng.uniform(0.0, 2.0 * math.pi, freqs.size)
    amp = 0.3e-3 * math.sqrt(2.0 / freqs.size)       # 0.3 mm rms in all

    def x(t):
        t = np.asarray(t, dtype=float)[..., None]
        s = np.sum(np.sin(2 * math.pi * freqs * t + phases), axis=-1)
        return amp * (s - np.sum(np.sin(phases)))
    return x


def lever_programs(rate_hz: float, seed: int) -> list[tuple[str, str, object, float, list]]:
    """``(name, program text, x(t) in m, duration s, stimulus times s)`` of each case."""
    sine = lambda t: 1e-3 * np.sin(2 * math.pi * 25.0 * np.asarray(t))    # noqa: E731
    ramp = lambda t: -0.05 * np.asarray(t)                                # noqa: E731
    pulses = [0.004, 0.008, 0.012, 0.044, 0.048, 0.052]
    train = poisson_train(rate_hz, RANDOM_DURATION_S, seed=seed).times_s
    return [
        ("lever sine", "x = 1 mm sin(2 pi 25 Hz t), 2 cycles, 3 pulses at 250 Hz per cycle",
         sine, 0.08, pulses),
        ("lever ramp", "x = -50 mm/s t for 0.1 s, one pulse at 20 ms", ramp, 0.1, [0.02]),
        ("lever random", f"multisine 0.5-50 Hz, 0.3 mm rms, 2 s; Poisson {rate_hz:g}/s "
         f"(seed {seed})", _multisine(seed), RANDOM_DURATION_S, list(train)),
    ]


def run_lever_cases(muscle: Muscle, *, dt: float = DEFAULT_DT, rate_hz: float = 20.0,
                    seed: int = 0, integrator: str = "implicitfast",
                    names: tuple[str, ...] | None = None) -> list[LeverCase]:
    """Run the lever cases and hold each to the closed form.

    Parameters
    ----------
    muscle : Muscle
        Parameters (SI; the linear model).
    dt : float
        Timestep, s.
    rate_hz : float
        The random case's Poisson rate, impulses/s.
    seed : int
        Seed of the random case's length and train.
    integrator : {"implicitfast", "implicit"}
        MuJoCo integrator.
    names : tuple of str, optional
        Run only these cases (default all).

    Returns
    -------
    list of LeverCase
    """
    cases = []
    for name, text, x, duration, stim in lever_programs(rate_hz, seed):
        if names is not None and name not in names:
            continue
        res = run_length_program(muscle, x, stim, dt, duration, integrator)
        want = force_imposed(muscle, res.time_s, res.x_command_m, res.stimulus_times_s)
        net = network_force(muscle, res.masses.m1, res.time_s, res.x_command_m,
                            res.stimulus_times_s)
        peak = float(np.max(np.abs(want)))
        cases.append(LeverCase(
            name=name, program=text, result=res,
            max_rel_error=float(np.max(np.abs(res.force_N - want)) / peak),
            max_rel_error_network=float(np.max(np.abs(res.force_N - net)) / peak)))
    return cases
