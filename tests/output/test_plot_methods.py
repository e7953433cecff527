"""Results draw themselves (python-control's convention): ``.plot(ax=None)`` returns the Axes.

Each result's plot is the figure its command writes: the lines drawn are the
result's own arrays (the simulated force, Eq. 7 at the same times, the
estimate's |H| and phase), checked against those arrays, and the command's
PNG is the same drawing saved. Records are short (0.3 s twitch, 8 s train,
2 x 2 periods of 2 s) on the exact lti engine: the figures' content does not
depend on the length.
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

import rig
from rig.analysis.drawing import subplots
from rig.analysis.response import FrequencyResponse
from rig.errors import ParameterError
from rig.output.bla_figure import plot_bla
from rig.output.plots import plot_response, plot_twitch, save_figure
from rig.workflows.experiments import ResponseResult

MUSCLE = rig.preset("plantaris")


@pytest.fixture
def twitch(lti_twitch):
    return lti_twitch


@pytest.fixture
def response(lti_response):
    return lti_response


@pytest.fixture(scope="module")
def periodic():
    return rig.response(MUSCLE, rig.Load(ke=647.2), periods=2, realisations=2, duration_s=2.0,
                        engine="lti")


def _labels(ax):
    return [ln.get_label() for ln in ax.lines]


def _png(fig, tmp_path, name):
    return save_figure(fig, tmp_path / name).read_bytes()


# --------------------------------------------------------------------------- twitch

def test_twitch_plot_draws_the_trace_its_closed_form_and_the_error(twitch):
    axes = twitch.plot()
    assert len(axes) == 2 and type(axes[0].figure.canvas).__name__ == "FigureCanvasAgg"
    top, bottom = axes
    assert _labels(top) == ["MuJoCo rig", "closed form, Eq. (7)"]
    r = twitch.recording
    sim, closed = top.lines
    np.testing.assert_array_equal(sim.get_xdata(), r.time_s * 1e3)     # ms
    np.testing.assert_array_equal(sim.get_ydata(), r.g_N)
    np.testing.assert_array_equal(closed.get_ydata(), twitch.force_closed_form_N)
    (err,) = bottom.lines
    np.testing.assert_array_equal(
        err.get_ydata(), 100 * (r.g_N - twitch.force_closed_form_N) / twitch.peak_force_N)
    assert "ke=66 g/mm M=300 g" in top.get_title()
    assert bottom.get_xlabel() == "time (ms)"


def test_twitch_plot_draws_on_the_axes_it_is_given(twitch):
    fig, ax = subplots()
    assert twitch.plot(ax=ax) is ax                 # one Axes: the traces only
    assert _labels(ax) == ["MuJoCo rig", "closed form, Eq. (7)"] and fig.axes == [ax]
    fig, pair = subplots(2, 1)
    out = twitch.plot(ax=pair)
    assert out is pair and [len(a.lines) for a in pair] == [2, 1] and len(fig.axes) == 2


def test_a_wrong_number_of_axes_is_refused(twitch, response):
    fig, three = subplots(3, 1)
    with pytest.raises(ParameterError, match="gives 3 axes; allowed: None"):
        twitch.plot(ax=three)
    with pytest.raises(ParameterError, match=r"one Axes \(the gain only\) or 2 Axes"):
        response.plot(ax=three)
    assert all(len(a.lines) == 0 for a in three)    # refused before drawing anything


def test_twitch_png_is_the_plot_saved(twitch, tmp_path):
    png = plot_twitch(twitch, tmp_path / "twitch.png").read_bytes()
    assert png == _png(twitch.plot()[0].figure, tmp_path, "again.png")


# --------------------------------------------------------------------------- response

def test_response_plot_draws_the_estimate_and_the_closed_form(response):
    gain, phase = response.plot()
    e = response.estimate
    keep = (e.frequency_hz > 0) & (e.frequency_hz <= 100.0)      # the command's 100 Hz
    assert _labels(gain) == ["rig (H1 estimate)", "closed form, Eq. (7)"]
    est, closed = gain.lines
    np.testing.assert_array_equal(est.get_xdata(), e.frequency_hz[keep])
    np.testing.assert_array_equal(est.get_ydata(), np.abs(e.H[keep]))
    np.testing.assert_array_equal(closed.get_ydata(), np.abs(response.closed_form[keep]))
    assert len(gain.collections) == 1                # the 95 % interval's band
    assert len(phase.lines) == 2
    np.testing.assert_array_equal(phase.lines[0].get_ydata(), np.degrees(np.angle(e.H[keep])))
    assert gain.get_xscale() == gain.get_yscale() == "log" and phase.get_xscale() == "log"
    assert "ke=66 g/mm" in gain.get_title()


def test_response_plot_on_one_axes_draws_the_gain(response):
    fig, ax = subplots()
    assert response.plot(ax=ax, f_max_hz=10.0) is ax
    assert _labels(ax) == ["rig (H1 estimate)", "closed form, Eq. (7)"]
    assert ax.lines[0].get_xdata().max() <= 10.0


def test_response_png_is_the_plot_saved(response, tmp_path):
    png = plot_response(response, tmp_path / "response.png").read_bytes()
    assert png == _png(response.plot()[0].figure, tmp_path, "again.png")


# --------------------------------------------------------------------------- FrequencyResponse

def test_frequency_response_plot_draws_the_estimate_alone(response):
    e = response.estimate
    gain, phase = e.plot()
    assert _labels(gain) == ["full-record estimate"] and len(phase.lines) == 1
    keep = e.frequency_hz > 0                         # every frequency: no f_max_hz by default
    np.testing.assert_array_equal(gain.lines[0].get_ydata(), e.gain[keep])
    fig, ax = subplots()
    assert e.plot(ax=ax, title="mine") is ax and ax.get_title() == "mine"


def test_frequency_response_unpacks_as_gain_phase_frequency():
    f = np.array([1.0, 2.0, 4.0, 8.0])
    H = np.array([1j, -1.0, -2j, 0.5])                # |H| and angle by hand
    fr = FrequencyResponse(f, H, np.ones(4), 8.0, np.ones(4), np.ones(4), np.zeros(4))
    gain, phase_deg, frequency_hz = fr
    np.testing.assert_array_equal(gain, [1.0, 1.0, 2.0, 0.5])
    np.testing.assert_allclose(phase_deg, [90.0, 180.0, -90.0, 0.0], atol=1e-12)  # round-off
    np.testing.assert_array_equal(frequency_hz, f)


# --------------------------------------------------------------------------- the periodic meter

def test_periodic_plot_draws_the_bla_and_its_levels(periodic):
    ax = periodic.plot()
    labels = _labels(ax)
    assert labels[:4] == ["BLA gain", "closed form, Eq. (7)", "noise level",
                          "nonlinear distortion level"]
    f = periodic.bla.frequency_hz
    keep = (f > 0) & (f <= 100.0)
    np.testing.assert_allclose(ax.lines[0].get_ydata(),
                               20 * np.log10(periodic.bla.gain[keep]), rtol=1e-12)  # round-off
    assert "How linear is it?" in ax.get_title() and "no distortion detected" in ax.get_title()
    fig, mine = subplots()
    assert periodic.plot(ax=mine) is mine and len(mine.lines) == len(ax.lines)


def test_periodic_pngs_are_the_plots_saved(periodic, tmp_path):
    bla_png = plot_bla(periodic, tmp_path / "bla.png").read_bytes()
    assert bla_png == _png(periodic.plot().figure, tmp_path, "again.png")
    # response.png of a periodic run stays the response figure, not its BLA figure
    resp_png = plot_response(periodic, tmp_path / "response.png").read_bytes()
    assert resp_png == _png(ResponseResult.plot(periodic)[0].figure, tmp_path, "resp.png")
    assert resp_png != bla_png


# --------------------------------------------------------------------------- side effects

def test_plot_imports_matplotlib_only_when_called_and_never_pyplot():
    code = """
import sys
import numpy as np
from rig.analysis.response import FrequencyResponse
f = np.array([1.0, 2.0])
fr = FrequencyResponse(f, np.array([1.0, 1j]), np.ones(2), 8.0, np.ones(2), np.ones(2),
                       np.zeros(2))
before = "matplotlib" in sys.modules
axes = fr.plot()
print(before, "matplotlib" in sys.modules, "matplotlib.pyplot" in sys.modules,
      type(axes[0].figure.canvas).__name__)
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, timeout=120).stdout.split()
    assert out == ["False", "True", "False", "FigureCanvasAgg"]
