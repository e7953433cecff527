"""The best linear approximation (BLA) with noise and nonlinear distortion told apart.

The robust method of Pintelon & Schoukens (*System Identification: A
Frequency Domain Approach*, 2nd ed. 2012, Sec. 4.3) and Schoukens, Vaes &
Pintelon (IEEE Control Syst. 36(3), 2016), for a point-process input: M
independent Poisson trains of period T, each played P times in its periodic
steady state (:mod:`rig.model.periodic`). At each DFT line k = 1, 2, ... of
the period (f_k = k/T):

* ``U_m(k) = sum_i exp(-2j pi f_k t_i)`` over the stimuli of one period of
  realisation m (impulses), the same in each of its periods;
* ``Y_mp(k)`` the DFT of the output over period p (N*s, the continuous
  transform, divided by the block mean's boxcar as in
  rig.analysis.spectra.estimate_frequency_response_full_record);
  (both from rig.analysis.line_spectra, re-exported here);
* ``Ybar_m = mean_p Y_mp`` and its noise variance ``s2_m = sum_p |Y_mp -
  Ybar_m|^2 / (P (P-1))`` (the period-to-period spread, 2(P-1) dof).

The BLA: the H1 form across realisations
----------------------------------------
``G(k) = sum_m conj(U_m) Ybar_m / sum_m |U_m|^2``, and not the textbook mean
of the ratios ``G_m = Ybar_m / U_m``. Why: a Poisson train's line amplitudes
are random (``|U_m(k)|^2`` is close to exponentially distributed about its
mean ``rate*T``), unlike the flat random-phase multisine the textbook form was
made for. A ratio divides the noise by ``|U_m|``, and ``E[1/|U|^2]`` of an
exponential variable is infinite, so a few near-empty lines dominate the mean
of ratios; the H1 form weights each realisation by its input power. For the
same data its noise variance ``s2/sum|U_m|^2`` is never above the ratio
form's ``s2 sum(1/|U_m|^2)/M^2`` (arithmetic vs harmonic mean; equal only for
equal amplitudes), which tests/analysis/test_bla.py checks against the
observed spread. And for a random input the BLA *is* ``E[conj(U) Y] /
E[|U|^2]``, which H1 estimates; the mean of ratios estimates ``E[Y/U]``, a
different thing for a nonlinear system when ``|U|`` is random.

Variances (output domain, N^2 s^2, per line)
--------------------------------------------
* total: ``s2_tot(k) = sum_m |Ybar_m - G U_m|^2 / (M-1)``, the
  realisation-to-realisation scatter about the BLA (a complex regression on
  one parameter: 2(M-1) dof); noise *and* stochastic nonlinear distortion;
* noise: ``s2_n(k) = mean_m s2_m(k)``, 2M(P-1) dof; period averaging leaves
  both on the same footing (each is a variance of a P-period mean).

Bands: the same bands as today's estimates, ``bins_per_band`` adjacent lines
from k = 1 (default 8, rig.workflows.experiments.RESPONSE_BINS_PER_BAND). The
band's BLA is the H1 over its lines and realisations, at the input-power
weighted mean frequency; its variances are the means over its lines (dof
``nu_t = 2 nb (M-1)``, ``nu_n = 2 nb M (P-1)``).

Scaling (the textbook convention: one realisation's frequency response)
----------------------------------------------------------------------
With ``ubar = sum |U|^2 / (M nb)`` the mean input power per line and
realisation, in N*s/impulse:

* ``noise_std = sqrt(s2_n/ubar)`` and ``distortion_std = sqrt((s2_tot -
  s2_n)/ubar)`` (0 where negative): the standard deviations of one
  realisation's period-averaged response at one line, so that a
  realisation's total spread is ``noise_std^2 + distortion_std^2``;
* ``bla_std = sqrt(s2_tot / sum|U|^2)``: the standard error of the band's
  BLA itself (``(noise^2 + distortion^2)/(M nb)``).

Intervals (95 %): ``s2 nu/chi2_{nu}`` for the total and the noise; for the
distortion (a difference of two variances) the modified large-sample interval
of Ting, Burdick, Graybill, Jeyaratnam & Lu (J. Stat. Comput. Simul. 35,
1990), clipped at 0; its coverage is checked by simulation in the tests.

Detection rule (family-wise 5 %)
--------------------------------
In each band tested, ``R = s2_tot / (s2_n + floor)`` against ``F(nu_t,
nu_n)``: for a linear system with Gaussian noise, stationary over the record
and flat across the band's lines, ``s2_tot`` and ``s2_n`` are independent
``sigma^2 chi2_nu / nu`` variables (period mean and period deviations of
Gaussian noise are independent), so ``R ~ F(nu_t, nu_n)`` exactly;
``p = 1 - F_cdf(R)``. ``floor`` is an optional known variance that is not
noise, repeats every period and differs between realisations - the aliasing
of the block-averaged force (:func:`aliasing_floor`); adding a known constant
to the denominator only makes the test conservative. So is the float64
round-off of the spectra (rig.analysis.line_spectra.roundoff_floor), always
added: without noise or aliasing (a step equal to the sample interval) the
realisations of an exact linear model still differ at round-off level, and
that must never read as distortion. Holm's step-down
procedure over the n bands tested (sort p ascending; reject while ``p_(i) <=
alpha/(n - i + 1)``) holds the family-wise false-alarm rate at ``alpha``
under any dependence; ``detected`` is any rejection (that is the Bonferroni
test ``min p <= alpha/n``), ``band_hz`` the span of the rejected bands.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import stats

from rig.analysis.line_spectra import (
    PeriodicSpectra,
    aliasing_floor,
    period_times_from_record,
    periodic_spectra,
    spectra_from_records,
)
from rig.errors import ParameterError

__all__ = [
    "BLAEstimate",
    "PeriodicSpectra",
    "aliasing_floor",
    "best_linear_approximation",
    "detect_nonlinear_distortion",
    "difference_interval",
    "holm_reject",
    "period_times_from_record",
    "periodic_spectra",
    "spectra_from_records",
]

#: Family-wise false-alarm rate of the detection rule.
ALPHA = 0.05
#: Bands tested by default, Hz (the paper's range; rig.workflows.experiments.BAND_HZ).
TEST_BAND_HZ = (0.5, 50.0)
def difference_interval(s1: np.ndarray, nu1: float, s2: np.ndarray, nu2: float,
                        level: float = 0.95) -> tuple[np.ndarray, np.ndarray]:
    """Interval on ``sigma1^2 - sigma2^2`` from independent ``s_i ~ sigma_i^2 chi2_nu_i / nu_i``.

    The modified large-sample (MLS) interval of Ting et al. (1990) (also
    Burdick & Graybill, *Confidence Intervals on Variance Components*, 1992,
    Sec. 3.3), two-sided at ``level``, its lower end clipped at 0. With
    ``a = (1 - level)/2``, ``F`` the upper quantiles:

    ``L = d - sqrt(G1^2 s1^2 + H2^2 s2^2 + G12 s1 s2)``,
    ``U = d + sqrt(H1^2 s1^2 + G2^2 s2^2 + H12 s1 s2)``, ``d = s1 - s2``,

    ``G_i = 1 - nu_i/chi2_{1-a}(nu_i)``, ``H_i = nu_i/chi2_a(nu_i) - 1``,
    ``G12 = ((F1 - 1)^2 - G1^2 F1^2 - H2^2)/F1`` with ``F1 = F_{1-a}(nu1, nu2)``,
    ``H12 = ((1 - F2)^2 - H1^2 F2^2 - G2^2)/F2`` with ``F2 = F_a(nu1, nu2)``.
    """
    a = (1.0 - level) / 2.0
    s1, s2 = np.asarray(s1, dtype=float), np.asarray(s2, dtype=float)
    G1 = 1.0 - nu1 / stats.chi2.ppf(1.0 - a, nu1)
    H1 = nu1 / stats.chi2.ppf(a, nu1) - 1.0
    G2 = 1.0 - nu2 / stats.chi2.ppf(1.0 - a, nu2)
    H2 = nu2 / stats.chi2.ppf(a, nu2) - 1.0
    F1 = stats.f.ppf(1.0 - a, nu1, nu2)
    F2 = stats.f.ppf(a, nu1, nu2)
    G12 = ((F1 - 1.0) ** 2 - G1 ** 2 * F1 ** 2 - H2 ** 2) / F1
    H12 = ((1.0 - F2) ** 2 - H1 ** 2 * F2 ** 2 - G2 ** 2) / F2
    d = s1 - s2
    lo = d - np.sqrt(np.maximum(G1 ** 2 * s1 ** 2 + H2 ** 2 * s2 ** 2 + G12 * s1 * s2, 0.0))
    hi = d + np.sqrt(np.maximum(H1 ** 2 * s1 ** 2 + G2 ** 2 * s2 ** 2 + H12 * s1 * s2, 0.0))
    return np.maximum(lo, 0.0), np.maximum(hi, 0.0)


def _chi2_interval(s, nu, level=0.95):
    a = (1.0 - level) / 2.0
    return s * nu / stats.chi2.ppf(1.0 - a, nu), s * nu / stats.chi2.ppf(a, nu)


@dataclass(frozen=True, eq=False)
class BLAEstimate:
    """The BLA, noise and distortion levels per band (see the module docstring).

    Attributes
    ----------
    frequency_hz : numpy.ndarray
        Band centre (input-power weighted mean of its lines), Hz.
    band_lo_hz, band_hi_hz : numpy.ndarray
        Lowest and highest line of each band, Hz.
    G : numpy.ndarray
        The BLA, N*s/impulse (complex).
    bla_var, noise_var, total_var, distortion_var, floor_var : numpy.ndarray
        (N*s/impulse)^2: the BLA's own variance (its standard error squared);
        one realisation's noise, total and distortion variances (distortion
        clipped at 0); the known floor (0 without one).
    distortion_var_raw : numpy.ndarray
        ``total_var - noise_var`` before clipping (may be negative).
    bla_var_ci, noise_var_ci, distortion_var_ci : tuple of numpy.ndarray
        95 % intervals (low, high) of those variances.
    dof_total, dof_noise : float
        Degrees of freedom ``2 nb (M-1)`` and ``2 nb M (P-1)``.
    ratio : numpy.ndarray
        The detection statistic ``total / (noise + floor + roundoff)``.
    p_value : numpy.ndarray
        ``1 - F_cdf(ratio; dof_total, dof_noise)`` per band.
    coherence : numpy.ndarray
        ``|S_uy|^2/(S_uu S_yy)`` of the period-averaged spectra over the band.
    s2_total_out, s2_noise_out : numpy.ndarray
        The same variances in the output domain, N^2 s^2 per line (a P-period mean).
    periods, realisations, bins_per_band : int
        P, M, nb.
    form : str
        ``"h1"`` (the rig's choice) or ``"ratio"`` (the textbook mean of G_m).
    roundoff_var : numpy.ndarray
        (N*s/impulse)^2: the float64 round-off floor of the spectra
        (rig.analysis.line_spectra.roundoff_floor), in the detection rule's
        denominator beside ``floor_var``; 0 (or None) for spectra without one.
    """

    frequency_hz: np.ndarray
    band_lo_hz: np.ndarray
    band_hi_hz: np.ndarray
    G: np.ndarray
    bla_var: np.ndarray
    noise_var: np.ndarray
    total_var: np.ndarray
    distortion_var: np.ndarray
    distortion_var_raw: np.ndarray
    floor_var: np.ndarray
    bla_var_ci: tuple
    noise_var_ci: tuple
    distortion_var_ci: tuple
    dof_total: float
    dof_noise: float
    ratio: np.ndarray
    p_value: np.ndarray
    coherence: np.ndarray
    s2_total_out: np.ndarray
    s2_noise_out: np.ndarray
    periods: int
    realisations: int
    bins_per_band: int
    form: str = "h1"
    roundoff_var: np.ndarray | None = None

    @property
    def gain(self) -> np.ndarray:
        """``|G|``, N*s/impulse."""
        return np.abs(self.G)

    @property
    def phase_deg(self) -> np.ndarray:
        """Phase of G, degrees in (-180, 180]."""
        p = np.degrees(np.angle(self.G))
        return np.where(p <= -180.0, p + 360.0, p)

    def gain_interval(self, level: float = 0.95) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """95 % interval on ``|G|`` and the phase half-width, degrees.

        A circular complex error of variance ``bla_var`` has ``bla_var/2`` in
        the gain's direction and across it; Student's t with ``dof_total``.
        """
        t = stats.t.ppf(0.5 + level / 2.0, self.dof_total)
        half = t * np.sqrt(self.bla_var / 2.0)
        g = self.gain
        with np.errstate(divide="ignore", invalid="ignore"):
            ph = np.degrees(np.minimum(np.where(g > 0, half / g, np.pi), np.pi))
        return np.maximum(g - half, 0.0), g + half, ph

    def to_dict(self, keep=None) -> dict:
        """Per-band JSON arrays (all stds in N*s/impulse), optionally a mask ``keep``."""
        keep = np.ones(self.G.size, dtype=bool) if keep is None else np.asarray(keep)

        def lst(a):
            return [float(v) for v in np.asarray(a, dtype=float)[keep]]

        glo, ghi, ph = self.gain_interval()
        return {
            "bla_gain": lst(self.gain), "bla_phase_deg": lst(self.phase_deg),
            "bla_gain_ci_low": lst(glo), "bla_gain_ci_high": lst(ghi),
            "bla_phase_ci_deg": lst(ph),
            "bla_std": lst(np.sqrt(self.bla_var)),
            "bla_std_ci_low": lst(np.sqrt(self.bla_var_ci[0])),
            "bla_std_ci_high": lst(np.sqrt(self.bla_var_ci[1])),
            "noise_std": lst(np.sqrt(self.noise_var)),
            "noise_std_ci_low": lst(np.sqrt(self.noise_var_ci[0])),
            "noise_std_ci_high": lst(np.sqrt(self.noise_var_ci[1])),
            "distortion_std": lst(np.sqrt(self.distortion_var)),
            "distortion_std_ci_low": lst(np.sqrt(self.distortion_var_ci[0])),
            "distortion_std_ci_high": lst(np.sqrt(self.distortion_var_ci[1])),
            "aliasing_floor_std": lst(np.sqrt(self.floor_var)),
            "bla_band_lo_hz": lst(self.band_lo_hz), "bla_band_hi_hz": lst(self.band_hi_hz),
            "distortion_p_value": lst(self.p_value),
            "bla_dof_total": float(self.dof_total), "bla_dof_noise": float(self.dof_noise),
            "bins_per_band": int(self.bins_per_band),
        }


def best_linear_approximation(spectra: PeriodicSpectra, *, bins_per_band: int = 8,
                              floor_gain=None, form: str = "h1") -> BLAEstimate:
    """The BLA, noise and nonlinear distortion levels per band (module docstring).

    Parameters
    ----------
    spectra : PeriodicSpectra
        From :func:`periodic_spectra` (P >= 2, M >= 2).
    bins_per_band : int
        Adjacent lines per band (>= 1); an incomplete last band is dropped.
    floor_gain : array_like, optional
        Known spread per line that repeats every period but not across
        realisations, N*s/impulse per line (:func:`aliasing_floor`). It is
        additive output, of power ``floor_gain^2`` times the input's mean
        line power (the mean ``|U|^2`` over all lines: a white train's
        stimuli per period); it enters the detection rule's denominator and
        ``floor_var`` on the same scale as ``noise_var``.
    form : {"h1", "ratio"}
        ``"h1"``: the rig's estimator. ``"ratio"``: the textbook mean of
        ``G_m = Ybar_m/U_m`` with ``noise_var = M * mean_m(s2_m/|U_m|^2)/M``
        and ``total_var`` the scatter of G_m (for comparison in the tests).

    Returns
    -------
    BLAEstimate

    Examples
    --------
    A pure gain of 0.5 N*s/impulse with noise is linear:

    >>> from rig.model.periodic import PeriodicLayout
    >>> rng = np.random.default_rng(0)
    >>> lay = PeriodicLayout(4.0, periods=2, realisations=4, samples_per_period=400)
    >>> trains = [np.sort(rng.uniform(0, 4.0, 80)).round(2) for _ in range(4)]
    >>> sp = periodic_spectra(np.zeros(lay.n_samples), lay, trains, 100.0)
    >>> Y = 0.5 * sp.U[:, None, :] + 0.01 * (rng.standard_normal(sp.Y.shape)
    ...                                      + 1j * rng.standard_normal(sp.Y.shape))
    >>> est = best_linear_approximation(PeriodicSpectra(sp.frequency_hz, sp.U, Y, 4.0))
    >>> bool(np.allclose(est.gain, 0.5, atol=0.01))
    True
    """
    if isinstance(bins_per_band, bool) or int(bins_per_band) != bins_per_band \
            or bins_per_band < 1:
        raise ParameterError(f"bins_per_band = {bins_per_band!r} is out of range; allowed: "
                             "an integer >= 1")
    if form not in ("h1", "ratio"):
        raise ParameterError(f"form = {form!r} is not known; allowed: 'h1' or 'ratio'")
    nb = int(bins_per_band)
    U, Y, f = spectra.U, spectra.Y, spectra.frequency_hz
    M, P, K = Y.shape
    if P < 2 or M < 2:
        raise ParameterError(f"periods = {P}, realisations = {M}; allowed: both >= 2")
    nbands = K // nb
    if nbands < 1:
        raise ParameterError(f"bins_per_band = {nb} exceeds the {K} lines; allowed: <= {K}")
    K = nbands * nb
    U, Y, f = U[:, :K], Y[:, :, :K], f[:K]
    Yb = Y.mean(axis=1)                                          # (M, K)
    s2_m = (np.abs(Y - Yb[:, None, :]) ** 2).sum(axis=1) / (P * (P - 1))
    u2 = np.abs(U) ** 2

    def band(x):                                                 # mean over a band's lines
        return x.reshape(x.shape[:-1] + (nbands, nb)).mean(axis=-1)

    W = band(u2.sum(axis=0)) * nb                                # sum |U|^2 per band
    ubar = W / (M * nb)
    if form == "h1":
        Gk = (np.conj(U) * Yb).sum(axis=0) / u2.sum(axis=0)
        E = Yb - Gk[None, :] * U
        s2_tot = band((np.abs(E) ** 2).sum(axis=0) / (M - 1))
        s2_n = band(s2_m.mean(axis=0))
        G = band((np.conj(U) * Yb).sum(axis=0)) * nb / W
        total_var, noise_var = s2_tot / ubar, s2_n / ubar
        bla_var = s2_tot / W
    else:
        Gm = Yb / U
        Gk = Gm.mean(axis=0)
        gvar = band((np.abs(Gm - Gk) ** 2).sum(axis=0) / (M - 1))   # one realisation's
        nvar = band((s2_m / u2).mean(axis=0))
        G = band(Gk)
        total_var, noise_var = gvar, nvar
        bla_var = gvar / (M * nb)
        s2_tot, s2_n = gvar * ubar, nvar * ubar
    # The floor is additive output (aliased lines): its power is the gain's
    # square times the input's mean line power (white: stimuli per period),
    # not the band's own |U|^2.
    white = float(np.mean(np.abs(spectra.U) ** 2))
    floor = (np.zeros(nbands) if floor_gain is None
             else band(np.asarray(floor_gain, dtype=float)[:K] ** 2) * white / ubar)
    # The float64 round-off floor (rig.analysis.line_spectra.roundoff_floor):
    # the output's own, and the input's phase error through the line's gain.
    roundoff = np.zeros(nbands)
    if spectra.roundoff_out_var is not None:
        ro = np.asarray(spectra.roundoff_out_var, dtype=float)[:K].copy()
        if spectra.roundoff_in_var is not None:
            ro += np.abs(Gk) ** 2 * np.asarray(spectra.roundoff_in_var)[:, :K].mean(axis=0)
        roundoff = band(ro) / ubar
    nu_t, nu_n = 2.0 * nb * (M - 1), 2.0 * nb * M * (P - 1)
    raw = total_var - noise_var
    with np.errstate(divide="ignore", invalid="ignore"):
        denom = noise_var + floor + roundoff
        ratio = np.where(denom > 0, total_var / np.where(denom > 0, denom, 1.0),
                         np.where(total_var > 0, np.inf, 1.0))
    p = stats.f.sf(ratio, nu_t, nu_n)
    s_uy = band((np.conj(U) * Yb).sum(axis=0))
    s_yy = band((np.abs(Yb) ** 2).sum(axis=0))
    with np.errstate(divide="ignore", invalid="ignore"):
        coh = np.clip(np.nan_to_num(np.abs(s_uy) ** 2 / (W / nb * s_yy), nan=0.0), 0.0, 1.0)
    fb = f.reshape(nbands, nb)
    return BLAEstimate(
        frequency_hz=band(u2.sum(axis=0) * f) * nb / W,
        band_lo_hz=fb[:, 0], band_hi_hz=fb[:, -1], G=G,
        bla_var=bla_var, noise_var=noise_var, total_var=total_var,
        distortion_var=np.maximum(raw, 0.0), distortion_var_raw=raw, floor_var=floor,
        roundoff_var=roundoff,
        bla_var_ci=_chi2_interval(bla_var, nu_t), noise_var_ci=_chi2_interval(noise_var, nu_n),
        distortion_var_ci=difference_interval(total_var, nu_t, noise_var, nu_n),
        dof_total=nu_t, dof_noise=nu_n, ratio=ratio, p_value=p, coherence=coh,
        s2_total_out=s2_tot, s2_noise_out=s2_n, periods=P, realisations=M,
        bins_per_band=nb, form=form)


def holm_reject(p_values, alpha: float = ALPHA) -> np.ndarray:
    """Holm's step-down procedure: which hypotheses are rejected at family-wise ``alpha``.

    Sort the n p-values ascending; reject the i-th smallest (i = 1 .. n) while
    ``p_(i) <= alpha / (n - i + 1)``; stop at the first that is not.

    Examples
    --------
    >>> holm_reject([0.01, 0.04, 0.03, 0.2], 0.05).tolist()
    [True, False, False, False]
    >>> holm_reject([0.001, 0.013, 0.02], 0.05).tolist()
    [True, True, True]
    """
    p = np.asarray(p_values, dtype=float)
    n = p.size
    reject = np.zeros(n, dtype=bool)
    for i, j in enumerate(np.argsort(p, kind="stable")):
        if p[j] <= alpha / (n - i):
            reject[j] = True
        else:
            break
    return reject


def detect_nonlinear_distortion(est: BLAEstimate, *, alpha: float = ALPHA,
                                band_hz=TEST_BAND_HZ) -> dict:
    """The family-wise detection rule (module docstring): Holm over the bands tested.

    Parameters
    ----------
    est : BLAEstimate
    alpha : float
        Family-wise false-alarm rate (0 < alpha < 1).
    band_hz : (float, float)
        Bands whose centre lies in ``[lo, hi]`` Hz are tested.

    Returns
    -------
    dict
        ``detected`` (bool), ``band_hz`` ([lo, hi] Hz spanned by the rejected
        bands, or None), ``max_ratio_db`` (largest ``10 log10(distortion /
        (noise + floor))`` over the bands tested, dB; None where no band shows
        a positive distortion estimate), ``method`` (the rule in words),
        ``alpha``, ``bands_tested``, ``bands_detected``, ``min_p_value``.
    """
    if not (0.0 < alpha < 1.0):
        raise ParameterError(f"alpha = {alpha!r} is out of range; allowed: 0 < alpha < 1")
    test = (est.frequency_hz >= band_hz[0]) & (est.frequency_hz <= band_hz[1])
    idx = np.flatnonzero(test)
    n = idx.size
    method = (f"Holm step-down over {n} bands in {band_hz[0]:g}-{band_hz[1]:g} Hz, family-wise "
              f"alpha {alpha:g}; per band F test of total (realisation-to-realisation, "
              f"{est.dof_total:g} dof) vs noise (period-to-period, {est.dof_noise:g} dof) "
              "variance" + (" plus the aliasing floor" if np.any(est.floor_var > 0) else ""))
    if n == 0:
        return {"detected": False, "band_hz": None, "max_ratio_db": None, "method": method,
                "alpha": alpha, "bands_tested": 0, "bands_detected": 0, "min_p_value": None}
    p = est.p_value[idx]
    rej = idx[holm_reject(p, alpha)]
    with np.errstate(divide="ignore", invalid="ignore"):
        ro = 0.0 if est.roundoff_var is None else est.roundoff_var[idx]
        dnr = est.distortion_var[idx] / (est.noise_var[idx] + est.floor_var[idx] + ro)
    pos = dnr[np.isfinite(dnr) & (dnr > 0)]
    inf = np.any(np.isinf(dnr))
    max_db = None if (pos.size == 0 and not inf) else (
        None if inf else float(10.0 * np.log10(pos.max())))
    return {"detected": bool(rej.size), "band_hz": ([float(est.band_lo_hz[rej].min()),
                                                     float(est.band_hi_hz[rej].max())]
                                                    if rej.size else None),
            "max_ratio_db": max_db, "method": method, "alpha": alpha, "bands_tested": int(n),
            "bands_detected": int(rej.size), "min_p_value": float(p.min())}
