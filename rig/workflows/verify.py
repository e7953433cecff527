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
"""

from __future__ import annotations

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

TWITCH_TOLERANCE = 0.005      # fraction of the twitch peak
GAIN_TOLERANCE = 0.01         # relative
PHASE_TOLERANCE_DEG = 1.0     # degrees
MIN_COHERENCE = 0.99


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

    @property
    def passed(self) -> bool:
        return all(c.passed for c in self.cases)

    def to_dict(self) -> dict:
        return {"passed": self.passed, "cases": [c.to_dict() for c in self.cases],
                "tolerances": {"twitch_rel_error": TWITCH_TOLERANCE,
                               "gain_rel_error": GAIN_TOLERANCE,
                               "phase_error_deg": PHASE_TOLERANCE_DEG,
                               "min_coherence": MIN_COHERENCE, "band_hz": list(BAND_HZ)},
                "settings": self.settings}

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
        lines.append(f"tolerances: twitch {100 * TWITCH_TOLERANCE:g}% of peak; gain "
                     f"{100 * GAIN_TOLERANCE:g}%, phase {PHASE_TOLERANCE_DEG:g} deg in "
                     f"{BAND_HZ[0]:g}-{BAND_HZ[1]:g} Hz where coherence > {MIN_COHERENCE:g}")
        lines.append("verify: " + ("PASSED" if self.passed else "FAILED"))
        return "\n".join(lines)


def run_verify(muscle: Muscle | None = None, *, dt: float = DEFAULT_DT,
               duration_s: float = RESPONSE_DURATION_S, rate_hz: float = RESPONSE_RATE_HZ,
               seed: int = 0, tail_s: float | None = None, integrator: str = "implicitfast",
               nthread: int | None = None,
               progress: ProgressFn | None = None, engine: str = "mujoco",
               loads: list[tuple[str, Load]] | None = None) -> VerifyReport:
    """Run the verification matrix (default muscle: plantaris).

    All twitches and random trains are simulated in one parallel batch.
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
                "integrator": integrator, "engine": engine}
    return VerifyReport(cases=cases, settings=settings)


def summary_numbers(report: VerifyReport) -> dict:
    """Worst errors over the matrix (for the README and benchmarks)."""
    d = [c.to_dict() for c in report.cases]
    return {"worst_twitch_rel_error": float(np.max([c["max_rel_error_twitch"] for c in d])),
            "worst_gain_rel_error": float(np.max([c["max_gain_rel_error"] or 0 for c in d])),
            "worst_phase_error_deg": float(np.max([c["max_phase_error_deg"] or 0 for c in d]))}
