"""The paper's open question put to the rig: why do Fig. 4's low-frequency gains miss?

Bawa, Mannard & Stein (1976) found Fig. 4's measured low-frequency gains
"below the predicted line" with small inertial masses and "above" it with
the largest, and named two causes they could not tell apart: "the static
friction of the pulley" or "some non-linearity in muscle". This module runs
the paper's protocol on the rig with each candidate switched on at a few
strengths (:data:`CANDIDATES`: pulley friction, series and parallel
stiffening, the nonlinear dashpot, force-velocity, saturation), plus the
linear rig as the control, and for each run:

1. simulates the elastic sweep (Figs. 2-3) and Fig. 4's inertial loads
   (40, 300 and 1500 g on 66 g/mm) with the same trains for every run
   (common random numbers: differences are the candidate's);
2. estimates B, kp, ki, C and beta from the sweep's recordings alone, the
   paper's way (straight line, Eq. 10) and by the exact Eq. (9) fit
   (:func:`rig.workflows.reproduce.fig23.analyse_fig2`, ``analyse_fig3``);
3. estimates Fig. 4's gains from the inertial recordings (under a variant by
   the frequency-response type's auto choice,
   :mod:`rig.workflows.reproduce.estimate`) and divides them by the linear
   prediction (Eq. 7) from each set of identified parameters
   (:mod:`rig.workflows.reproduce.gain_ratio`);
4. puts the run's recordings, with 1 % measurement noise, to ``rig
   identify``'s lack-of-fit test (:mod:`rig.workflows.reproduce.misfit`): its
   p-value says whether a lab would have seen that the linear model does
   not fit, before trusting the parameters.

Friction acts on a load with a mass only (the massless node of an elastic
load cannot carry it, :meth:`Nonlinearity.for_load`), so its elastic sweep is
the control's, bit for bit: it is simulated once and shared.

Units: the paper's at the edges (g weight, g/mm, g*s/mm, grams of mass,
mm/s), SI inside.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from rig.engines import ProgressFn, simulate
from rig.errors import ParameterError
from rig.model.builder import DEFAULT_DT
from rig.model.nonlinearity import LINEAR, VARIANTS, Nonlinearity
from rig.model.params import Muscle
from rig.workflows.experiments import response_condition, response_result
from rig.workflows.reproduce.estimate import response_result_any_end
from rig.workflows.reproduce.gain_ratio import LOW_FREQ_BAND_HZ, run_rows, summary
from rig.workflows.reproduce.misfit import lack_of_fit_of_run
from rig.workflows.reproduce.protocol import DEFAULT, Protocol, check_protocol, protocol_loads

#: Longest train of an open-questions run, s: 10 s (+ the 2 s silent tail) hold 18 DFT bins
#: in the 0.5-2 Hz band, and keep the default study (17 runs, 166 conditions) and the
#: reproduction beside it within about 15 minutes on 2 shared cores; the paper's
#: protocol otherwise (springs, loads, rate).
OPEN_QUESTIONS_MAX_DURATION_S = 10.0


@dataclass(frozen=True)
class Candidate:
    """One candidate cause of Fig. 4's misfit: a variant and the strengths it is tried at.

    Attributes
    ----------
    name : str
        What it is (``"pulley friction"``).
    field : str
        The :class:`rig.model.nonlinearity.Nonlinearity` field it sets.
    strengths : tuple of float
        Study strengths in ``strength_unit``: the value, or 1/vmax (s/mm) for
        ``fv_vmax`` and 1/N (1/impulse) for ``act_max``.
    strength_unit : str
        Unit of the strengths (paper units).
    """

    name: str
    field: str
    strengths: tuple
    strength_unit: str

    def __post_init__(self) -> None:
        if self.field not in VARIANTS:
            raise ParameterError(f"field = {self.field!r} is not a variant; allowed: "
                                 f"{', '.join(VARIANTS)}")
        if not self.strengths or any(not s > 0 for s in self.strengths):
            raise ParameterError(f"strengths = {self.strengths!r} ({self.strength_unit}) of "
                                 f"{self.name!r}: allowed: one or more values > 0")

    @property
    def option(self) -> str:
        """The command-line option of the variant (``--friction``)."""
        return VARIANTS[self.field][0]

    def value(self, strength: float) -> float:
        """The option's value (paper units) at a study strength: s, or 1/s for vmax and N."""
        return 1.0 / strength if self.field in ("fv_vmax", "act_max") else float(strength)

    def nonlinearity(self, strength: float) -> Nonlinearity:
        """The variant at a study strength."""
        return Nonlinearity.from_paper_units(**{self.field: self.value(strength)})


#: The candidates of the default study, strengths in the paper's units. In a train at
#: 20/s on plantaris the series spring stretches ~1 mm, the parallel spring shortens
#: ~2.5 mm, the contractile node moves at tens of mm/s and the active state averages
#: rate/beta = 1.5 impulses (sd 0.9); each pair of strengths was chosen (a first look,
#: the quick protocol) to move the identified parameters by about 10-20 % and 40-90 %:
#: e.g. the series spring's tangent ki + 3 ki3 x2^2 rises by 3*15/220 = 20 % at 1 mm.
#: Friction costs three conditions a strength (its sweep is shared), so it gets four.
CANDIDATES = (
    Candidate("pulley friction", "friction", (3.0, 10.0, 30.0, 100.0), "g"),
    Candidate("series stiffening", "ki3", (3.0, 15.0), "g/mm^3"),
    Candidate("parallel stiffening", "kp3", (0.1, 0.5), "g/mm^3"),
    Candidate("nonlinear dashpot", "B2", (0.01, 0.04), "g*s^2/mm^2"),
    Candidate("force-velocity", "fv_vmax", (1.0 / 1000.0, 1.0 / 250.0), "s/mm (1/vmax)"),
    Candidate("saturation", "act_max", (1.0 / 4.0, 1.0 / 2.5), "1/impulse (1/N)"),
)
#: One strength each (the stronger), for ``rig reproduce --quick --open-questions``.
QUICK_CANDIDATES = tuple(replace(c, strengths=c.strengths[-1:]) for c in CANDIDATES)


def open_questions_protocol(protocol: Protocol) -> Protocol:
    """The protocol of the study: ``protocol`` with trains of at most 10 s."""
    return replace(protocol, name=f"{protocol.name} open-questions",
                   duration_s=min(protocol.duration_s, OPEN_QUESTIONS_MAX_DURATION_S))


def _runs(candidates) -> list[dict]:
    """The runs of a study: the control, then every candidate at every strength."""
    runs = [{"label": "linear", "candidate": None, "strength": 0.0, "nl": LINEAR}]
    for c in candidates:
        for s in c.strengths:
            runs.append({"label": f"{c.option} {c.value(s):g}", "candidate": c,
                         "strength": float(s), "nl": c.nonlinearity(s)})
    return runs


def _sweep_varies(nl: Nonlinearity, sweep_loads) -> bool:
    """Whether a variant changes any condition of the elastic sweep (friction does not)."""
    return any(not nl.for_load(ld).is_linear for ld in sweep_loads)


def run_open_questions(muscle: Muscle, protocol: Protocol = DEFAULT, candidates=CANDIDATES, *,
                       seed: int = 0, dt: float = DEFAULT_DT, integrator: str = "implicitfast",
                       nthread: int | None = None, progress: ProgressFn | None = None,
                       engine: str = "mujoco", band_hz: tuple = LOW_FREQ_BAND_HZ) -> dict:
    """Run the study and return the ``open_questions`` section of results.json.

    Parameters
    ----------
    muscle : Muscle
        The linear part of the simulated muscle (SI); each candidate bends it.
    protocol : Protocol
        :data:`rig.workflows.reproduce.DEFAULT` or ``QUICK``; trains are cut to
        at most :data:`OPEN_QUESTIONS_MAX_DURATION_S` (:func:`open_questions_protocol`).
    candidates : sequence of Candidate
        Default :data:`CANDIDATES`.
    seed : int
        Seed of the trains: the sweep's condition i and Fig. 4's load j use
        ``seed + i`` and ``seed + n_sweep + j``, as ``rig reproduce`` does,
        the same in every run.
    dt : float
        Timestep, s (one for every condition; the variants run on MuJoCo).
    integrator, nthread, progress, engine
        As :func:`rig.workflows.reproduce.run_reproduction`; every variant
        needs ``engine="mujoco"``.
    band_hz : tuple of float
        The low-frequency band, Hz (:data:`rig.workflows.reproduce.gain_ratio.LOW_FREQ_BAND_HZ`).

    Returns
    -------
    dict
        JSON-ready: ``candidates`` (one row per run and way of predicting),
        ``band_hz`` and its reason, the ratio's and interval's definitions,
        ``lack_of_fit``, ``verdict`` and ``curves`` (for fig4-candidates.png).
    """
    if callable(dt):
        raise ParameterError('dt="auto" is not allowed for the open questions: the step is '
                             "chosen by the linear model's error, which a variant does not "
                             "have; allowed: dt in s (default 2e-05)", arguments=("dt",))
    if engine != "mujoco":
        raise ParameterError(f"engine={engine!r} is not allowed for the open questions: "
                             "lti runs the linear model only and mjx ignores the tendon "
                             'polynomials; allowed: engine="mujoco"')
    prot = open_questions_protocol(protocol)
    check_protocol(prot)
    loads = protocol_loads(prot)
    n_sweep = len(loads["sweep"])
    runs = _runs(candidates)
    conds, where = [], []
    for r, run in enumerate(runs):
        groups = ["fig4"]
        if r == 0 or _sweep_varies(run["nl"], loads["sweep"]):
            groups.insert(0, "sweep")
        for g in groups:
            for j, ld in enumerate(loads[g]):
                conds.append(response_condition(
                    muscle, ld, dt=dt, duration_s=prot.duration_s, rate_hz=prot.rate_hz,
                    seed=seed + j + (n_sweep if g == "fig4" else 0), integrator=integrator,
                    name=f"{run['label']} {g} {j}", nonlinearity=run["nl"].for_load(ld)))
                where.append((r, g))
    recs = simulate(conds, nthread=nthread, progress=progress, engine=engine)
    by = {(r, g): [] for r in range(len(runs)) for g in ("sweep", "fig4")}
    for rec, key in zip(recs, where):
        by[key].append(rec)
    rows, curves = [], {}
    control_sweep = None
    seeds = ([seed + j for j in range(n_sweep)]
             + [seed + n_sweep + j for j in range(len(loads["fig4"]))])
    for r, run in enumerate(runs):
        respond = response_result if run["nl"].is_linear else response_result_any_end
        sweep = ([respond(x, prot.bins_per_band) for x in by[(r, "sweep")]]
                 if by[(r, "sweep")] else control_sweep)
        if r == 0:
            control_sweep = sweep
        fig4 = [respond(x, prot.bins_per_band) for x in by[(r, "fig4")]]
        misfit = lack_of_fit_of_run([x.recording for x in sweep + fig4], seeds)
        got, curve = run_rows(muscle, prot, run, sweep, fig4, band_hz,
                              sweep_shared=not by[(r, "sweep")], misfit=misfit)
        rows += got
        curves[run["label"]] = curve
    out = summary(rows, band_hz)
    out["protocol"] = {"springs_g_per_mm": list(prot.springs_g_per_mm), "n_weak": prot.n_weak,
                       "fig4_masses_g": [40.0, 300.0, 1500.0], "fig4_ke_g_per_mm": 66.0,
                       "duration_s": prot.duration_s, "rate_hz": prot.rate_hz,
                       "bins_per_band": prot.bins_per_band, "seed": seed, "dt_s": dt,
                       "integrator": integrator, "engine": engine,
                       "duration_rule": f"the reproduction's trains cut to at most "
                                        f"{OPEN_QUESTIONS_MAX_DURATION_S:g} s",
                       "trains": "the same seeds in every run (common random numbers)",
                       "friction_sweep": "friction acts on loads with a mass only, so a "
                                         "friction run's elastic sweep is the linear one "
                                         "(simulated once, shared)",
                       "n_conditions_simulated": len(conds)}
    out["candidate_list"] = [{"name": c.name, "variant": c.field, "option": c.option,
                              "strengths": list(c.strengths), "strength_unit": c.strength_unit,
                              "values_paper_units": [c.value(s) for s in c.strengths]}
                             for c in candidates]
    out["curves"] = curves
    return out


__all__ = ["CANDIDATES", "Candidate", "OPEN_QUESTIONS_MAX_DURATION_S", "QUICK_CANDIDATES",
           "open_questions_protocol", "run_open_questions"]
