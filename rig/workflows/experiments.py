"""Simulated experiments: a twitch and a random-train frequency response.

Each function simulates with the engine, analyses the recording the way the
paper did, and puts the closed form beside the result. Results are frozen
dataclasses; ``to_dict()`` gives the JSON the CLI prints (SI units, unit in
every key).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from rig.theory import closed_form as cf
from rig.analysis.fitting import SecondOrderFit, fit_second_order
from rig.model.builder import DEFAULT_DT, friction_creep
from rig.model.nonlinearity import LINEAR, Nonlinearity
from rig.model.params import Load, Muscle
from rig.io.recording import Recording
from rig.engines import Condition, ProgressFn, simulate
from rig.io.noise import add_noise, noise_seed_sequence  # noqa: F401 - the old import path
from rig.theory.predict import Prediction
from rig.analysis.spectra import FrequencyResponse, estimate_frequency_response_full_record
from rig.model.stimulus import single_stimulus
# the random train's condition and tail, under their old import path
from rig.workflows.trains import (  # noqa: F401
    ANALYSIS_INTERVAL_S,
    RESPONSE_DURATION_S,
    RESPONSE_RATE_HZ,
    RESPONSE_TAIL_S,
    TAIL_TIME_CONSTANTS,
    TAIL_TOLERANCE,
    analysis_average_steps,
    check_tail,
    default_tail_s,
    response_condition,
)

#: Default twitch record, s (the 1500 g oscillation, period ~0.2 s, has died out).
TWITCH_DURATION_S = 1.0
#: Adjacent DFT bins averaged per estimate: 8/66 s = 0.12 Hz resolution.
RESPONSE_BINS_PER_BAND = 8
#: Band of the comparisons and of the second-order fit, Hz (the paper's range).
BAND_HZ = (0.5, 50.0)


def load_label(load: Load) -> str:
    """Short label in the paper's units (``ke=66 g/mm M=300 g``)."""
    if load.is_isometric:
        return "isometric"
    p = load.to_paper_units()
    s = f"ke={p['ke']:g} g/mm"
    if load.M > 0:
        s += f" M={p['M']:g} g"
    if load.D > 0:
        s += f" D={p['D']:g} g*s/mm"
    return s


def parameters_dict(muscle: Muscle, load: Load) -> dict:
    """Muscle and load in SI and in the paper's units, JSON-ready (inf -> null)."""
    return {"muscle_si": muscle.to_si(), "muscle_paper_units": muscle.to_paper_units(),
            "load_si": load.to_dict("si"), "load_paper_units": load.to_dict("paper")}


def nonlinearity_dict(rec: Recording) -> dict:
    """The variants of a run, JSON-ready (rig.model.nonlinearity), with the friction creep.

    The closed-form columns beside a run are the linear model's (Eqs. 7, 8):
    with a variant on, their difference is the variant's effect, not an error.
    A run with friction also reports how fast the held load creeps
    (rig.model.builder.friction_creep), per load mass.
    """
    nl = Nonlinearity.from_dict(rec.meta.get("nonlinearity"))
    d = nl.to_dict()
    if nl.friction:
        d["friction_creep"] = [friction_creep(nl, rec.muscle, rec.load, rec.meta["dt_s"])]
    if not nl.is_linear:
        d["closed_form_is_linear"] = True
    return d


# --------------------------------------------------------------------------- twitch

@dataclass(frozen=True, eq=False)
class TwitchResult:
    """A simulated twitch beside its closed form (Eqs. 7, 21).

    Attributes
    ----------
    recording : Recording
        The simulation (one stimulus at t = 0, every step logged).
    force_closed_form_N : numpy.ndarray
        Eq. (7) transducer force at the recording's times, N.
    force_network_N : numpy.ndarray
        The same for the engine's network with its node masses, N.
    peak_force_N, time_to_peak_s : float
        Of the simulated trace, N and s.
    oscillation_period_s : float or None
        Damped-oscillation period measured on the simulated trace, s.
    oscillation_period_closed_form_s : float or None
        From the complex poles of Eq. (7), s.
    max_rel_error : float
        max |g_sim - g_closed| / max |g_closed| (dimensionless).
    max_rel_error_network : float
        Same against the node-mass network: the engine's own integration error.
    prediction : rig.theory.predict.Prediction or None
        The step's predicted error and its bound, known before the run
        (:func:`rig.twitch` sets it; ``to_dict()`` then ends with its keys).
    """

    recording: Recording
    force_closed_form_N: np.ndarray
    force_network_N: np.ndarray
    peak_force_N: float
    time_to_peak_s: float
    oscillation_period_s: float | None
    oscillation_period_closed_form_s: float | None
    max_rel_error: float
    max_rel_error_network: float
    extra: dict = field(default_factory=dict)
    prediction: Prediction | None = None

    def __repr__(self) -> str:
        r = self.recording

        def ms(t):
            return "none" if t is None else f"{1e3 * t:.4g} ms"
        return (f"<TwitchResult {load_label(r.load)}, engine {r.meta.get('engine', 'mujoco')}, "
                f"dt {r.meta.get('dt_s')} s: {r.time_s.size} samples\n"
                f" peak {self.peak_force_N:.4g} N at {ms(self.time_to_peak_s)}, period "
                f"{ms(self.oscillation_period_s)} (closed form "
                f"{ms(self.oscillation_period_closed_form_s)}), max error "
                f"{100 * self.max_rel_error:.3g} % of the peak>")

    def plot(self, ax=None):
        """Draw the twitch beside its closed form (Eq. 7), the error (% of the peak) below.

        The twitch command's ``twitch.png`` is this drawing
        (:func:`rig.analysis.drawing.draw_twitch`), saved.

        Parameters
        ----------
        ax : matplotlib.axes.Axes or pair of Axes, optional
            None: a new Figure (its own Agg canvas, never pyplot's) with both
            panels. One Axes: the two traces only, drawn on it. Two: the
            traces and the error.

        Returns
        -------
        matplotlib.axes.Axes or numpy.ndarray of Axes
            ``ax`` when given; else the new Figure's two axes.
        """
        from rig.analysis.drawing import draw_twitch
        r = self.recording
        return draw_twitch(r.time_s, r.g_N, self.force_closed_form_N, ax,
                           peak_N=self.peak_force_N,
                           title=f"Twitch, {load_label(r.load)}  (dt = {r.meta['dt_s']:g} s)")

    @property
    def idealisation_rel_error(self) -> float:
        """max |g_network - g_closed| / max |g_closed|: what the node masses alone cost."""
        closed = self.force_closed_form_N
        return float(np.max(np.abs(self.force_network_N - closed)) / np.max(np.abs(closed)))

    def to_dict(self, every: int = 1) -> dict:
        """JSON-ready dict; arrays thinned to every ``every``-th sample."""
        r = self.recording
        sl = slice(None, None, max(1, int(every)))
        return {
            "peak_force_N": self.peak_force_N,
            "time_to_peak_s": self.time_to_peak_s,
            "oscillation_period_s": self.oscillation_period_s,
            "oscillation_period_closed_form_s": self.oscillation_period_closed_form_s,
            "max_rel_error": self.max_rel_error,
            "max_rel_error_network": self.max_rel_error_network,
            "idealisation_rel_error": self.idealisation_rel_error,
            "peak_force_closed_form_N": float(np.max(np.abs(self.force_closed_form_N))),
            "load": load_label(r.load),
            **parameters_dict(r.muscle, r.load),
            "nonlinearity": nonlinearity_dict(r),
            "provenance": {**{k: r.meta[k] for k in ("dt_s", "integrator", "mujoco_version",
                                                     "rig_version", "node_mass_m1_kg",
                                                     "node_mass_m2_kg")},
                           "engine": r.meta.get("engine", "mujoco")},
            "time_s": r.time_s[sl].tolist(),
            "force_sim_N": r.g_N[sl].tolist(),
            "force_closed_form_N": self.force_closed_form_N[sl].tolist(),
            **({} if self.prediction is None else self.prediction.to_dict()),
        }


def twitch_result(rec: Recording) -> TwitchResult:
    """Analyse a single-stimulus recording against the closed form."""
    muscle, load = rec.muscle, rec.load
    t = rec.time_s
    closed = cf.twitch(muscle, load, t, "g")
    m2 = rec.meta["node_mass_m2_kg"]
    net = cf.twitch(muscle, load, t, "g", node_masses=(rec.meta["node_mass_m1_kg"],
                                                       0.0 if m2 is None else m2))
    scale = float(np.max(np.abs(closed)))
    feats = cf.twitch_features(t, rec.g_N)
    return TwitchResult(
        recording=rec, force_closed_form_N=closed, force_network_N=net,
        peak_force_N=float(feats["peak"]), time_to_peak_s=float(feats["time_to_peak_s"]),
        oscillation_period_s=feats["oscillation_period_s"],
        oscillation_period_closed_form_s=cf.oscillation_period_s(muscle, load),
        max_rel_error=float(np.max(np.abs(rec.g_N - closed)) / scale),
        max_rel_error_network=float(np.max(np.abs(rec.g_N - net)) / scale))


def twitch_condition(muscle: Muscle, load: Load, *, dt: float = DEFAULT_DT,
                     duration_s: float = TWITCH_DURATION_S, integrator: str = "implicitfast",
                     name: str = "twitch",
                     nonlinearity: Nonlinearity | None = None) -> Condition:
    """The Condition of a twitch: one stimulus at t = 0 (``nonlinearity``: the variants)."""
    return Condition(muscle, load, single_stimulus(duration_s), dt=dt, integrator=integrator,
                     name=name, nonlinearity=LINEAR if nonlinearity is None else nonlinearity)


def run_twitches(muscle: Muscle, loads: list[Load], **kwargs) -> list[TwitchResult]:
    """Twitches under several loads, simulated in parallel (see :func:`twitch_condition`)."""
    progress = kwargs.pop("progress", None)
    nthread = kwargs.pop("nthread", None)
    engine = kwargs.pop("engine", "mujoco")
    conds = [twitch_condition(muscle, ld, name=load_label(ld), **kwargs) for ld in loads]
    return [twitch_result(r) for r in simulate(conds, nthread=nthread, progress=progress,
                                               engine=engine)]


def run_twitch(muscle: Muscle, load: Load, **kwargs) -> TwitchResult:
    """One twitch of :func:`run_twitches`: no preflight, no prediction.

    :func:`rig.twitch` (rig.workflows.prepared) is the public one: the same
    condition and analysis, after the checks a command makes and with the
    step's predicted error.
    """
    return run_twitches(muscle, [load], **kwargs)[0]


# --------------------------------------------------------------------------- response

@dataclass(frozen=True, eq=False)
class ResponseResult:
    """A random-train frequency response beside the closed form (Eqs. 7, 8).

    Attributes
    ----------
    recording : Recording
        The simulation (block-averaged to the analysis interval).
    estimate : FrequencyResponse
        H1 estimate of G from the stimulus train and the transducer force.
    closed_form : numpy.ndarray
        Eq. (7) at the estimate's frequencies, N*s per impulse (complex).
    fit : SecondOrderFit or None
        Second-order fit (Eq. 8 form) over ``BAND_HZ``: alpha, beta, G0; None
        for loads with mass or damping, which Eq. (8) does not describe.
    prediction : rig.theory.predict.Prediction or None
        The step's predicted twitch error and its bound, known before the run
        (:func:`rig.response` sets it; ``to_dict()`` then ends with its keys).
    """

    recording: Recording
    estimate: FrequencyResponse
    closed_form: np.ndarray
    fit: SecondOrderFit | None
    prediction: Prediction | None = None

    def __repr__(self) -> str:
        r, e, err = self.recording, self.estimate, self.errors()
        f = e.frequency_hz
        span = f"{f.min():.4g}-{f.max():.4g} Hz" if f.size else "no frequencies"
        if err["n_frequencies"]:
            vs = (f"against Eq. (7) in {BAND_HZ[0]:g}-{BAND_HZ[1]:g} Hz: gain "
                  f"{100 * err['max_gain_rel_error']:.3g} %, phase "
                  f"{err['max_phase_error_deg']:.3g} deg at most")
        else:
            vs = "no frequency with coherence > 0.99 to compare with Eq. (7)"
        fit = ("" if self.fit is None else
               f"; Eq. (8) fit alpha {self.fit.alpha_per_s:.4g} 1/s, beta "
               f"{self.fit.beta_per_s:.4g} 1/s, G0 {self.fit.G0:.4g} N*s/impulse")
        return (f"<{type(self).__name__} {load_label(r.load)}, engine "
                f"{r.meta.get('engine', 'mujoco')}, dt {r.meta.get('dt_s')} s: {e.method} "
                f"estimate, {f.size} frequencies {span}\n {vs}{fit}>")

    def plot(self, ax=None, *, f_max_hz: float = 100.0):
        """Draw the estimate's gain and phase beside the closed form's (Eq. 7), as Fig. 4.

        The response command's ``response.png`` is this drawing
        (:func:`rig.analysis.drawing.draw_frequency_response`), saved.

        Parameters
        ----------
        ax : matplotlib.axes.Axes or pair of Axes, optional
            None: a new Figure (its own Agg canvas, never pyplot's) with the
            gain above the phase. One Axes: the gain only, drawn on it. Two:
            the gain and the phase.
        f_max_hz : float
            Highest frequency drawn, Hz (the command's 100 Hz by default).

        Returns
        -------
        matplotlib.axes.Axes or numpy.ndarray of Axes
            ``ax`` when given; else the new Figure's two axes.
        """
        from rig.analysis.drawing import draw_frequency_response
        return draw_frequency_response(
            self.estimate, ax, closed_form=self.closed_form, f_max_hz=f_max_hz,
            label="rig (H1 estimate)",
            title=f"Frequency response, {load_label(self.recording.load)}")

    def errors(self, band_hz=BAND_HZ, min_coherence: float = 0.99) -> dict:
        """Max gain relative error and phase error (deg) in the band where coherence is high."""
        f = self.estimate.frequency_hz
        ok = (f >= band_hz[0]) & (f <= band_hz[1]) & (self.estimate.coherence > min_coherence)
        if not ok.any():
            return {"max_gain_rel_error": None, "max_phase_error_deg": None, "n_frequencies": 0}
        H, Hc = self.estimate.H[ok], self.closed_form[ok]
        gain_err = np.abs(np.abs(H) / np.abs(Hc) - 1.0)
        phase_err = np.abs(np.degrees(np.angle(H / Hc)))
        return {"max_gain_rel_error": float(gain_err.max()),
                "max_phase_error_deg": float(phase_err.max()),
                "n_frequencies": int(ok.sum())}

    def to_dict(self, f_max_hz: float = 100.0) -> dict:
        """JSON-ready dict (frequencies up to ``f_max_hz``): ``rig response --json``'s keys."""
        return {**self._keys(f_max_hz),
                **({} if self.prediction is None else self.prediction.to_dict())}

    def _keys(self, f_max_hz: float) -> dict:
        """The estimate's keys beside the closed form, without the prediction."""
        e, r = self.estimate, self.recording
        keep = (e.frequency_hz > 0) & (e.frequency_hz <= f_max_hz)
        H, Hc = e.H[keep], self.closed_form[keep]
        return {
            "frequency_hz": e.frequency_hz[keep].tolist(),
            "gain_sim": np.abs(H).tolist(),
            "gain_closed_form": np.abs(Hc).tolist(),
            "phase_sim_deg": np.degrees(np.angle(H)).tolist(),
            "phase_closed_form_deg": np.degrees(np.angle(Hc)).tolist(),
            "coherence": e.coherence[keep].tolist(),
            "gain_ci_low": e.gain_ci_low[keep].tolist(),
            "gain_ci_high": e.gain_ci_high[keep].tolist(),
            "alpha_fit_per_s": None if self.fit is None else self.fit.alpha_per_s,
            "beta_fit_per_s": None if self.fit is None else self.fit.beta_per_s,
            "G0_fit": None if self.fit is None else self.fit.G0,
            "alpha_closed_form_per_s": (cf.alpha(r.muscle, r.load) if
                                        (r.load.is_elastic or r.load.is_isometric) else None),
            "beta_true_per_s": r.muscle.beta,
            "G0_closed_form": float(abs(cf.G(r.muscle, r.load, 0.0))),
            "fit_band_hz": list(BAND_HZ),
            **self.errors(),
            "load": load_label(r.load),
            **parameters_dict(r.muscle, r.load),
            "nonlinearity": nonlinearity_dict(r),
            "provenance": {**{k: r.meta[k] for k in ("dt_s", "integrator", "mujoco_version",
                                                     "rig_version", "seed", "stimulus",
                                                     "node_mass_m1_kg", "node_mass_m2_kg",
                                                     "sample_interval_s")},
                           "engine": r.meta.get("engine", "mujoco"),
                           "noise_fraction": r.meta.get("noise_fraction", 0.0)},
        }


def response_result(rec: Recording, bins_per_band: int = RESPONSE_BINS_PER_BAND, *,
                    tail_checked: bool = False) -> ResponseResult:
    """Estimate G from a random-train recording and fit Eq. (8) to it.

    The H1 estimate is taken over the full record, averaged over bands of
    adjacent frequencies (rig.analysis.spectra.estimate_frequency_response_full_record),
    which is exact for a record that ends at rest.

    Raises
    ------
    ParameterError, rig.errors.CheckFailed
        If the force has not died out by the end of the record
        (:func:`rig.workflows.trains.check_tail`; skipped with
        ``tail_checked``: a noisy record's noise-free force was checked).
    """
    if not tail_checked:
        check_tail(rec)
    y = rec.g_N
    est = estimate_frequency_response_full_record(
        rec.stimulus_times_s, y, rec.sample_rate_hz, average_steps=rec.meta["average_steps"],
        step_s=rec.meta["dt_s"], bins_per_band=bins_per_band)
    return result_of_estimate(rec, est)


def result_of_estimate(rec: Recording, est: FrequencyResponse) -> ResponseResult:
    """A recording's estimate with the closed form (Eq. 7) beside it and, for an elastic or
    isometric load, the Eq. (8) fit over BAND_HZ (whichever estimator made ``est``)."""
    closed = cf.G(rec.muscle, rec.load, 2j * np.pi * est.frequency_hz)
    fit = None
    if rec.load.is_elastic or rec.load.is_isometric:
        # Eq. (8) is the elastic-load model; an inertial load is not second order.
        fit = fit_second_order(est.frequency_hz, est.H, weights=None, f_lo_hz=BAND_HZ[0],
                               f_hi_hz=BAND_HZ[1])
    return ResponseResult(recording=rec, estimate=est, closed_form=closed, fit=fit)


def run_responses(muscle: Muscle, loads: list[Load], *,
                  bins_per_band: int = RESPONSE_BINS_PER_BAND,
                  progress: ProgressFn | None = None, nthread: int | None = None,
                  engine: str = "mujoco", noise_fraction: float = 0.0,
                  noise_seed: int | None = None, **kwargs) -> list[ResponseResult]:
    """Random-train responses under several loads, simulated in parallel.

    ``noise_fraction`` adds seeded white noise to the transducer force
    (:func:`add_noise`); the tail check judges the noise-free force.
    """
    conds = [response_condition(muscle, ld, name=load_label(ld), **kwargs) for ld in loads]
    recs = simulate(conds, nthread=nthread, progress=progress, engine=engine)
    return [analyse_response(r, noise_fraction=noise_fraction, seed=kwargs.get("seed", 0),
                             noise_seed=noise_seed, bins_per_band=bins_per_band) for r in recs]


def analyse_response(rec: Recording, *, noise_fraction: float = 0.0, seed: int = 0,
                     noise_seed: int | None = None,
                     bins_per_band: int = RESPONSE_BINS_PER_BAND) -> ResponseResult:
    """The response of one noise-free random-train recording, measurement noise added.

    The tail check judges the noise-free force (:func:`rig.workflows.trains.check_tail`); the
    noise (:func:`rig.io.noise.add_noise`, ``noise_fraction`` of the force's
    std, its stream from ``seed`` and the load or from ``noise_seed``) is
    added after it, then :func:`response_result` estimates and fits.
    """
    if noise_fraction > 0:
        check_tail(rec)
        return response_result(add_noise(rec, noise_fraction, seed, noise_seed=noise_seed),
                               bins_per_band, tail_checked=True)
    return response_result(rec, bins_per_band)
