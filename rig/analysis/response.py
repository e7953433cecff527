"""The frequency-response type every estimator of the rig returns.

One type for the three estimators: Welch's H1
(:func:`rig.analysis.spectra.estimate_frequency_response`), the full-record
H1 (:func:`rig.analysis.spectra.estimate_frequency_response_full_record`)
and the local polynomial method (:mod:`rig.analysis.lpm`, the one
``rig identify`` uses). ``method`` says which made it; the local polynomial
estimate also carries its per-bin variance, noise level and DFT bins.

As python-control's frequency responses, it unpacks as ``gain, phase_deg,
frequency_hz = fr`` and draws itself (``fr.plot()``, gain and phase against
log frequency, rig.analysis.drawing).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

__all__ = ["FrequencyResponse", "METHODS"]

#: The estimators, by the name a FrequencyResponse records.
METHODS = ("welch", "full-record", "local-polynomial")


@dataclass(frozen=True, eq=False)
class FrequencyResponse:
    """A frequency response estimated from a stimulus train and an output.

    Attributes
    ----------
    frequency_hz : numpy.ndarray
        Frequencies, Hz, positive (the zero-frequency bin is left out: the
        segment detrend, or the record's mean, removes it).
    H : numpy.ndarray
        Complex frequency response; output unit * s per impulse when the
        input is in impulses/s (N*s/impulse for a force in N).
    coherence : numpy.ndarray
        Magnitude-squared coherence, dimensionless, in [0, 1].
    n_averages : float
        Effective number of independent averages ``n_d`` (segments
        corrected for overlap, :func:`rig.analysis.spectra.effective_number_of_averages`;
        bins per band for the full record; ``dof / 2`` for the local
        polynomial method).
    gain_ci_low, gain_ci_high : numpy.ndarray
        95 % confidence interval on ``|H|``, same unit as ``H``.
    phase_ci_deg : numpy.ndarray
        95 % half-width of the confidence interval on the phase, degrees.
    n_segments : int
        Number of (overlapping) segments averaged (1: the full record).
    segment_s : float
        Segment length, s (the record length for the full-record and local
        polynomial estimates); the frequency resolution is ``1/segment_s`` Hz.
    fs_hz : float
        Sampling rate of the signals analysed, Hz.
    method : str
        The estimator (:data:`METHODS`): ``"welch"``, ``"full-record"`` or
        ``"local-polynomial"``.
    bins : numpy.ndarray of int or None
        DFT bins k of the record (``frequency_hz = k / segment_s``); local
        polynomial only.
    H_var : numpy.ndarray or None
        Variance of ``H`` (complex, ``E|H - G|**2``), (unit of H)**2; local
        polynomial only.
    noise_var : numpy.ndarray or None
        Output noise variance at each bin, ``E|V(k)|**2`` of the DFT sum,
        (output unit)**2; local polynomial only.
    dof : float
        Real degrees of freedom of ``noise_var`` (local polynomial; nan
        otherwise).

    Examples
    --------
    >>> f = np.array([1.0, 2.0, 4.0])
    >>> fr = FrequencyResponse(f, np.array([1j, -1.0, -1j]), np.ones(3), 8.0,
    ...                        np.ones(3), np.ones(3), np.zeros(3))
    >>> fr.phase_deg, fr.method
    (array([ 90., 180., -90.]), 'welch')
    >>> fr.band(1.5, 4.0).frequency_hz
    array([2., 4.])
    >>> gain, phase_deg, frequency_hz = fr        # as python-control's mag, phase, omega
    >>> gain
    array([1., 1., 1.])
    """

    frequency_hz: np.ndarray
    H: np.ndarray
    coherence: np.ndarray
    n_averages: float
    gain_ci_low: np.ndarray
    gain_ci_high: np.ndarray
    phase_ci_deg: np.ndarray
    n_segments: int = 0
    segment_s: float = float("nan")
    fs_hz: float = float("nan")
    method: str = "welch"
    bins: np.ndarray | None = None
    H_var: np.ndarray | None = None
    noise_var: np.ndarray | None = None
    dof: float = float("nan")

    @property
    def record_s(self) -> float:
        """Record length of a full-record or local polynomial estimate, s (``segment_s``)."""
        return self.segment_s

    @property
    def gain(self) -> np.ndarray:
        """``|H|``, output unit * s per impulse (N*s/impulse)."""
        return np.abs(self.H)

    @property
    def phase_deg(self) -> np.ndarray:
        """Phase of ``H``, degrees, wrapped to (-180, 180]."""
        p = np.degrees(np.angle(self.H))
        return np.where(p <= -180.0, p + 360.0, p)

    @property
    def unwrapped_phase_deg(self) -> np.ndarray:
        """Phase of ``H``, degrees, unwrapped from the lowest frequency up."""
        return np.degrees(np.unwrap(np.angle(self.H)))

    def __iter__(self):
        """``gain, phase_deg, frequency_hz = fr``, as python-control's ``mag, phase, omega``.

        In the rig's units rather than control's (rad, rad/s): ``gain`` is the
        magnitude ``|H|`` (the ``gain`` property, not dB), output unit * s per
        impulse: N*s per impulse for a force, the unit the closed form (Eq. 7)
        and the fits use; ``phase_deg`` is the ``phase_deg`` property, degrees
        wrapped to (-180, 180]; ``frequency_hz`` is in Hz (the estimate's own
        array). All three have one value per frequency.
        """
        return iter((self.gain, self.phase_deg, self.frequency_hz))

    def __repr__(self) -> str:
        f = self.frequency_hz
        if f.size == 0:
            return f"<FrequencyResponse {self.method}: no frequencies>"
        g = self.gain
        return (f"<FrequencyResponse {self.method}: {f.size} frequencies {f.min():.4g}-"
                f"{f.max():.4g} Hz, fs {self.fs_hz:.4g} Hz, segment {self.segment_s:.4g} s\n"
                f" |H| {g.min():.3g}..{g.max():.3g} N*s/impulse (of a force), coherence median "
                f"{np.median(self.coherence):.3g} (min {np.min(self.coherence):.3g}), "
                f"n_averages {self.n_averages:.4g}>")

    def plot(self, ax=None, *, f_max_hz: float = math.inf, title: str | None = None):
        """Draw the gain (log-log, with its 95 % interval) and the phase against frequency.

        The response command's figure without the closed form
        (:func:`rig.analysis.drawing.draw_frequency_response`).

        Parameters
        ----------
        ax : matplotlib.axes.Axes or pair of Axes, optional
            None: a new Figure (its own Agg canvas, never pyplot's) with the
            gain above the phase. One Axes: the gain only, drawn on it. Two:
            the gain and the phase.
        f_max_hz : float
            Highest frequency drawn, Hz.
        title : str, optional
            Title of the gain's panel.

        Returns
        -------
        matplotlib.axes.Axes or numpy.ndarray of Axes
            ``ax`` when given; else the new Figure's two axes.
        """
        from rig.analysis.drawing import draw_frequency_response
        return draw_frequency_response(self, ax, f_max_hz=f_max_hz,
                                       label=f"{self.method} estimate", title=title)

    def band_mask(self, f_lo_hz: float, f_hi_hz: float) -> np.ndarray:
        """Boolean mask of ``f_lo_hz <= frequency_hz <= f_hi_hz`` (Hz)."""
        return (self.frequency_hz >= f_lo_hz) & (self.frequency_hz <= f_hi_hz)

    def band(self, f_lo_hz: float, f_hi_hz: float) -> "FrequencyResponse":
        """A copy restricted to ``f_lo_hz <= frequency_hz <= f_hi_hz`` (Hz)."""
        m = self.band_mask(f_lo_hz, f_hi_hz)
        opt = {k: getattr(self, k)[m] for k in ("bins", "H_var", "noise_var")
               if getattr(self, k) is not None}
        return replace(
            self, frequency_hz=self.frequency_hz[m], H=self.H[m],
            coherence=self.coherence[m], gain_ci_low=self.gain_ci_low[m],
            gain_ci_high=self.gain_ci_high[m], phase_ci_deg=self.phase_ci_deg[m], **opt)

    def flipped(self) -> "FrequencyResponse":
        """The response of the sign-inverted output (``H -> -H``; all else unchanged)."""
        return replace(self, H=-self.H)

    def to_dict(self) -> dict:
        """JSON-ready dictionary: plain lists and floats, ``H`` split into
        real and imaginary parts, units in the key names (``H_var`` and
        ``noise_var`` where the estimator gives them)."""
        def lst(a):
            return [float(v) for v in np.asarray(a, dtype=float)]

        out = {
            "frequency_hz": lst(self.frequency_hz),
            "H_real": lst(self.H.real),
            "H_imag": lst(self.H.imag),
            "gain": lst(self.gain),
            "phase_deg": lst(self.phase_deg),
            "unwrapped_phase_deg": lst(self.unwrapped_phase_deg),
            "coherence": lst(self.coherence),
            "gain_ci_low": lst(self.gain_ci_low),
            "gain_ci_high": lst(self.gain_ci_high),
            "phase_ci_deg": lst(self.phase_ci_deg),
            "n_averages": float(self.n_averages),
            "n_segments": int(self.n_segments),
            "segment_s": float(self.segment_s),
            "fs_hz": float(self.fs_hz),
            "method": self.method,
        }
        if self.H_var is not None:
            out.update({"H_var": lst(self.H_var), "noise_var": lst(self.noise_var),
                        "dof": float(self.dof)})
        return out
