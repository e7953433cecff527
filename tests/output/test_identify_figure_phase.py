"""The phase panel of identify's per-recording figure shows the phase only where it is known
(issue 13, section 7): noise above ~50 Hz no longer unwraps into thousands of degrees."""

import numpy as np
import pytest

from rig import Load, Muscle
from rig.identify import identify, synthetic_recording
from rig.output import identify_report
from rig.output.identify_report import PHASE_CI_MAX_DEG, supported_phase

MUSCLE = Muscle.from_paper_units(ki=380, kp=103, B=6.4, C=999, beta=13.08)   # Table 1


@pytest.fixture(scope="module")
def result():
    # 10 % noise on 16 s at ke 30 g/mm: the coherence falls below 0.2 above ~60 Hz
    recs = [synthetic_recording(MUSCLE, Load.from_paper_units(ke=30), duration_s=16.0, seed=1,
                                noise_fraction=0.10),
            synthetic_recording(MUSCLE, Load.isometric(), duration_s=16.0, seed=2,
                                noise_fraction=0.10)]
    return identify(recs)


def _phase_lines(result, folder, monkeypatch):
    """The phase axes' estimate line of each recording figure, as drawn."""
    from rig.identify import drawing as plots          # the report saves its drawings
    made = []

    def capture(*args, **kw):
        out = plots_subplots(*args, **kw)
        made.append(out)
        return out

    plots_subplots = plots.subplots
    monkeypatch.setattr(plots, "subplots", capture)
    identify_report.write_outputs(result, folder)
    lines = []
    for _fig, axes in made:
        if np.ndim(axes) == 1 and len(axes) == 2:                 # gain above phase
            lines.append((axes[1].get_lines()[0], axes[1]))      # the estimate, drawn first
    return lines


def test_the_phase_is_drawn_only_where_its_interval_is_narrow(result, tmp_path, monkeypatch):
    sp = result.analyses[0].spectrum
    # the case is real: unwrapped over every bin, the noise walks the phase past 1000 deg
    assert np.abs(np.degrees(np.unwrap(np.angle(sp.H)))).max() > 1000.0
    lines = _phase_lines(result, tmp_path, monkeypatch)
    assert len(lines) == 2
    line, ax = lines[0]
    y = np.asarray(line.get_ydata(), dtype=float)
    shown = np.isfinite(y)
    np.testing.assert_array_equal(shown, sp.phase_ci_deg <= PHASE_CI_MAX_DEG)
    # Eq. (8) with a delay of at most the delay grid (20 ms, 72 deg at 10 Hz) lies in
    # (-180 - 360 f * 0.02, 0) deg; a shown bin is within 45 deg of the truth (95 %): with
    # 90 deg for the fit's own error and the odd bin, bounded by -180 - 720 - 90 at 100 Hz
    assert y[shown].max() < 90.0 and y[shown].min() > -180.0 - 7.2 * 100 - 90.0
    lo, hi = ax.get_ylim()
    assert lo > -1100.0 and hi < 200.0                     # the axis follows what is shown
    # below 20 Hz the phase is known everywhere here (coherence ~1): all of it is drawn
    assert shown[sp.frequency_hz < 20.0].all()


def test_supported_phase_unwraps_over_the_shown_bins_only():
    class Sp:                                              # a delay of 5 ms, 0.5-100 Hz
        f = np.linspace(0.5, 100.0, 200)
        H = np.exp(-2j * np.pi * f * 5e-3)
        phase_ci_deg = np.where((f > 40) & (f < 60), 120.0, 5.0)
    H = Sp.H.copy()
    H[(Sp.f > 40) & (Sp.f < 60)] = np.exp(1j * np.linspace(0, 40, 40))[:int(
        np.count_nonzero((Sp.f > 40) & (Sp.f < 60)))]     # noise: any phase
    Sp.H = H
    ph, shown = supported_phase(Sp)
    assert not shown[(Sp.f > 40) & (Sp.f < 60)].any() and np.isnan(ph[~shown]).all()
    # the exact phase of the delay, -360 f d deg, across the gap (at most 36 deg a step)
    np.testing.assert_allclose(ph[shown], -360.0 * Sp.f[shown] * 5e-3, atol=1e-9)


def test_a_model_reference_keeps_one_bad_pair_of_bins_from_shifting_the_rest():
    class Sp:                                              # the phase of a 5 ms delay
        f = np.linspace(0.5, 100.0, 200)
        H = np.exp(-2j * np.pi * f * 5e-3)
        phase_ci_deg = np.full(f.size, 5.0)
    ref = Sp.H.copy()
    H = Sp.H.copy()
    H[100] *= np.exp(1j * np.radians(100.0))               # two neighbours 200 deg apart:
    H[101] *= np.exp(-1j * np.radians(100.0))              # over 180, unwrapping slips
    Sp.H = H
    alone, _ = supported_phase(Sp)
    exact = -360.0 * Sp.f * 5e-3
    assert abs(alone[150] - exact[150]) == pytest.approx(360.0, abs=1e-6)   # the slip
    ph, shown = supported_phase(Sp, ref)
    assert shown.all()
    np.testing.assert_allclose(np.delete(ph, [100, 101]), np.delete(exact, [100, 101]),
                               atol=1e-9)                 # the rest where they belong
    np.testing.assert_allclose(ph[[100, 101]], exact[[100, 101]] + [100.0, -100.0], atol=1e-9)

