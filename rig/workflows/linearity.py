"""How linear is it? The periodic response experiment (``rig response --periods --realisations``).

M independent Poisson trains of period T, each played P times after one
leading transient period (rig.model.periodic), simulated as one record; the
best linear approximation with its noise and distortion levels
(rig.analysis.bla), the family-wise detection of nonlinear distortion, and the
closed form beside it. The result extends today's
:class:`~rig.workflows.experiments.ResponseResult`: its ``estimate`` is the
BLA (so the Eq. (8) fit, the errors against the closed form and the response
figure work unchanged), and ``to_dict()`` adds the per-band BLA keys and the
``nonlinear_distortion`` summary.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from rig.analysis import bla
from rig.analysis.fitting import fit_second_order
from rig.analysis.response import FrequencyResponse
from rig.engines import Condition, ProgressFn, simulate
from rig.errors import ParameterError
from rig.io.noise import add_noise
from rig.io.recording import Recording
from rig.model.builder import DEFAULT_DT
from rig.model.params import Load, Muscle
from rig.model.periodic import PeriodicLayout, periodic_poisson_design
from rig.theory import closed_form as cf
from rig.theory.aliasing import stepped_gain
from rig.workflows.experiments import (
    BAND_HZ,
    RESPONSE_BINS_PER_BAND,
    ResponseResult,
    load_label,
)
from rig.workflows.trains import RESPONSE_RATE_HZ, analysis_average_steps, default_tail_s

__all__ = ["PeriodicResponseResult", "analyse_periodic", "check_period", "periodic_condition",
           "periodic_response_result", "run_periodic_response", "run_periodic_responses"]

#: Default period, s, for the Python API (the CLI's is --duration).
PERIOD_S = 8.0


@dataclass(frozen=True, eq=False)
class PeriodicResponseResult(ResponseResult):
    """A periodic-design response: the BLA beside the closed form.

    Attributes
    ----------
    bla : rig.analysis.bla.BLAEstimate
        BLA, noise and distortion levels per band.
    nonlinear_distortion : dict
        :func:`rig.analysis.bla.detect_nonlinear_distortion`.
    layout : rig.model.periodic.PeriodicLayout
        Where the realisations and periods are in the recording.
    """

    bla: bla.BLAEstimate | None = None
    nonlinear_distortion: dict | None = None
    layout: PeriodicLayout | None = None

    def __repr__(self) -> str:
        lay, nd, f = self.layout, self.nonlinear_distortion, self.estimate.frequency_hz
        if nd["detected"]:
            lo, hi = nd["band_hz"]
            verdict = (f"nonlinear distortion detected in {lo:.4g}-{hi:.4g} Hz "
                       f"({nd['bands_detected']} of {nd['bands_tested']} bands)")
        else:
            verdict = f"no nonlinear distortion detected ({nd['bands_tested']} bands tested)"
        span = f"{f.min():.4g}-{f.max():.4g} Hz" if f.size else "no frequencies"
        return (f"<PeriodicResponseResult {load_label(self.recording.load)}: T "
                f"{lay.period_s:g} s, P {lay.periods}, M {lay.realisations}; BLA at "
                f"{f.size} frequencies {span}\n {verdict}>")

    def plot(self, ax=None, *, f_max_hz: float = 100.0, title: str | None = None):
        """Draw the BLA with its noise and nonlinear distortion levels and the closed form.

        The periodic response command's ``bla.png`` is this drawing
        (:func:`rig.analysis.drawing.draw_bla`), saved; its ``response.png``
        is ``ResponseResult.plot(result)``.

        Parameters
        ----------
        ax : matplotlib.axes.Axes, optional
            Drawn on; None: a new Figure (its own Agg canvas, never pyplot's).
        f_max_hz : float
            Highest frequency drawn, Hz.
        title : str, optional
            Default: the load, the design (T, P, M) and the detection's verdict.

        Returns
        -------
        matplotlib.axes.Axes
        """
        from rig.analysis.drawing import draw_bla
        if title is None:
            lay, nd = self.layout, self.nonlinear_distortion
            verdict = "distortion detected" if nd["detected"] else "no distortion detected"
            title = (f"How linear is it? {load_label(self.recording.load)}: T {lay.period_s:g} "
                     f"s, P {lay.periods}, M {lay.realisations}; {verdict}")
        return draw_bla(self.bla, ax, closed_form=self.closed_form,
                        detection=self.nonlinear_distortion, f_max_hz=f_max_hz, title=title)

    def _keys(self, f_max_hz: float) -> dict:
        """Today's response keys, the per-band BLA keys and the distortion summary."""
        d = super()._keys(f_max_hz)
        f = self.estimate.frequency_hz
        keep = (f > 0) & (f <= f_max_hz)
        lay = self.layout
        return {**d, **self.bla.to_dict(keep),
                "nonlinear_distortion": self.nonlinear_distortion,
                "periodic": {"period_s": lay.period_s, "periods": lay.periods,
                             "realisations": lay.realisations,
                             "transient_periods": lay.transient_periods}}


def check_period(muscle: Muscle, load: Load, period_s: float) -> None:
    """Refuse a period shorter than the slowest mode's settling time (the default tail).

    Raises
    ------
    ParameterError
        Naming ``duration_s`` (the period), the value and the least period allowed.
    """
    need = default_tail_s(muscle, load)
    if not period_s >= need * (1.0 - 1e-12):
        raise ParameterError(
            f"duration_s = {period_s:g} s is too short a period for the periodic design: the "
            f"slowest mode must settle within one period; allowed: duration_s >= {need:.3g} s "
            "(10 time constants of the slowest mode, at least 2 s: the default tail_s)",
            arguments=("duration_s", "tail_s"))


def periodic_condition(muscle: Muscle, load: Load, *, periods: int, realisations: int,
                       duration_s: float = PERIOD_S, dt: float = DEFAULT_DT,
                       rate_hz: float = RESPONSE_RATE_HZ, seed: int = 0,
                       integrator: str = "implicitfast", name: str = "periodic response",
                       nonlinearity=None, tail_s=None):
    """The Condition of a periodic experiment and its design (T = ``duration_s``).

    ``tail_s`` is accepted and ignored: the periodic design has no silent tail.

    Returns
    -------
    (Condition, rig.model.periodic.PeriodicDesign)
    """
    del tail_s
    check_period(muscle, load, duration_s)
    avg = analysis_average_steps(dt)
    design = periodic_poisson_design(rate_hz, duration_s, periods, realisations, seed=seed,
                                     dt=dt, average_steps=avg)
    extra = {} if nonlinearity is None else {"nonlinearity": nonlinearity}
    cond = Condition(muscle, load, design.train, dt=dt, integrator=integrator, name=name,
                     average_steps=avg, **extra)
    return cond, design


def periodic_response_result(rec: Recording, bins_per_band: int = RESPONSE_BINS_PER_BAND, *,
                             floor: bool = True) -> PeriodicResponseResult:
    """BLA, noise and distortion of a periodic recording (its meta ``periodic`` says where).

    Parameters
    ----------
    rec : Recording
        A recording of :func:`run_periodic_responses` (or one read back from a file).
    bins_per_band : int
        Lines per band.
    floor : bool
        Put the aliasing floor of the block-averaged force, predicted from
        the recording's linear muscle and load as stepped
        (rig.theory.aliasing.stepped_gain,
        rig.analysis.bla.aliasing_floor), into the detection rule.
    """
    if "periodic" not in rec.meta:
        raise ParameterError("the recording has no periodic layout (meta 'periodic'); "
                             "allowed: a recording of rig.response(..., periods=P, "
                             "realisations=M)")
    lay = PeriodicLayout.from_meta(rec.meta["periodic"])
    fs = rec.sample_rate_hz
    times = bla.period_times_from_record(rec.stimulus_times_s, lay, fs)
    avg, dt = int(rec.meta["average_steps"]), float(rec.meta["dt_s"])
    sp = bla.periodic_spectra(rec.g_N, lay, times, fs, average_steps=avg, step_s=dt)
    muscle, load = rec.muscle, rec.load

    def gain_at(f):
        return cf.G(muscle, load, 2j * np.pi * np.asarray(f))

    fl = None
    if floor:
        model = stepped_gain(muscle, load, dt=dt, integrator=rec.meta.get("integrator",
                                                                          "implicitfast"),
                             period_s=lay.period_s)
        fl = bla.aliasing_floor(sp.frequency_hz, model, sample_interval_s=1.0 / fs, step_s=dt,
                                average_steps=avg)
    est = bla.best_linear_approximation(sp, bins_per_band=bins_per_band, floor_gain=fl)
    glo, ghi, ph = est.gain_interval()
    fr = FrequencyResponse(frequency_hz=est.frequency_hz, H=est.G, coherence=est.coherence,
                           n_averages=float(lay.realisations * est.bins_per_band),
                           gain_ci_low=glo, gain_ci_high=ghi, phase_ci_deg=ph,
                           n_segments=lay.realisations * lay.periods, segment_s=lay.period_s,
                           fs_hz=fs, method="bla")
    fit = None
    if load.is_elastic or load.is_isometric:
        fit = fit_second_order(fr.frequency_hz, fr.H, weights=None, f_lo_hz=BAND_HZ[0],
                               f_hi_hz=BAND_HZ[1])
    return PeriodicResponseResult(
        recording=rec, estimate=fr, closed_form=gain_at(fr.frequency_hz), fit=fit, bla=est,
        nonlinear_distortion=bla.detect_nonlinear_distortion(est, band_hz=BAND_HZ),
        layout=lay)


def run_periodic_responses(muscle: Muscle, loads: list[Load], *, periods: int,
                           realisations: int, bins_per_band: int = RESPONSE_BINS_PER_BAND,
                           progress: ProgressFn | None = None, nthread: int | None = None,
                           engine: str = "mujoco", noise_fraction: float = 0.0,
                           noise_seed: int | None = None, **kwargs) -> list:
    """Periodic-design responses under several loads (see :func:`periodic_condition`).

    ``noise_fraction`` adds seeded white noise to the force
    (rig.workflows.experiments.add_noise, one stream per load). The
    recording's meta gains ``periodic`` (rig.model.periodic.PeriodicLayout.to_meta:
    P, M, T and the sample range of every realisation and period).
    """
    pairs = [periodic_condition(muscle, ld, periods=periods, realisations=realisations,
                                name=load_label(ld), **kwargs) for ld in loads]
    recs = simulate([c for c, _ in pairs], nthread=nthread, progress=progress, engine=engine)
    return [analyse_periodic(rec, design, noise_fraction=noise_fraction,
                             seed=kwargs.get("seed", 0), noise_seed=noise_seed,
                             bins_per_band=bins_per_band)
            for rec, (_, design) in zip(recs, pairs)]


def analyse_periodic(rec: Recording, design, *, noise_fraction: float = 0.0, seed: int = 0,
                     noise_seed: int | None = None,
                     bins_per_band: int = RESPONSE_BINS_PER_BAND) -> PeriodicResponseResult:
    """The BLA of one noise-free periodic recording of ``design``, measurement noise added.

    The recording's meta gains ``periodic`` (the design's layout); the noise
    is :func:`rig.io.noise.add_noise` (``noise_fraction`` of the force's std,
    its stream from ``seed`` and the load or from ``noise_seed``).
    """
    rec = replace(rec, meta={**rec.meta, "periodic": design.layout.to_meta()})
    if noise_fraction > 0:
        rec = add_noise(rec, noise_fraction, seed, noise_seed=noise_seed)
    return periodic_response_result(rec, bins_per_band)


def run_periodic_response(muscle: Muscle, load: Load, **kwargs) -> PeriodicResponseResult:
    """Simulate one periodic experiment and estimate its BLA (see :func:`run_periodic_responses`).

    Examples
    --------
    >>> import rig
    >>> res = run_periodic_response(rig.preset("plantaris"), rig.Load(ke=647.2),
    ...                             periods=2, realisations=2, duration_s=2.0, engine="lti")
    >>> res.nonlinear_distortion["detected"]
    False
    """
    return run_periodic_responses(muscle, [load], **kwargs)[0]
