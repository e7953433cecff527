"""Identify's results draw themselves and print short (python-control's convention).

``IdentifyResult.plot`` is the drawing ``rig identify --out`` saves (one drawing of each
figure): it returns the Axes, draws on a Figure with its own Agg canvas, and never
touches pyplot or the backend. The reprs are a few lines, never an array.
"""

import matplotlib
import numpy as np
import pytest

from rig import Load, Muscle
from rig.errors import ParameterError
from rig.identify import identify, synthetic_recording
from rig.identify.result import Estimate
from rig.identify.sysid import SysidResult

MUSCLE = Muscle.from_paper_units(ki=500, kp=200, B=9, C=1000, beta=40)


@pytest.fixture(scope="module")
def result():
    recs = [synthetic_recording(MUSCLE, ld, duration_s=8, seed=i, noise_fraction=0.05)
            for i, ld in enumerate([Load.from_paper_units(ke=30), Load.isometric()])]
    return identify(recs)


def test_plot_returns_the_axes_on_an_agg_figure_and_leaves_pyplot_alone(result):
    import matplotlib.pyplot as plt
    backend, before = matplotlib.get_backend(), plt.get_fignums()
    ax = result.plot()                                  # Fig. 2
    assert type(ax.figure.canvas).__name__ == "FigureCanvasAgg"
    # the two recordings' alphas with their intervals, and the joint fit's Eq. (9)
    assert len(ax.containers) == 2 and "joint fit, Eq. (9)" in [ln.get_label()
                                                                for ln in ax.get_lines()]
    gain, phase = result.plot(figure=1)                 # the isometric recording
    assert gain.get_yscale() == "log" and phase.get_xlabel() == "frequency (Hz)"
    assert "ke inf g/mm" in gain.get_title()
    assert result.plot(figure="fig3").get_xlabel().startswith("1/ke")
    assert matplotlib.get_backend() == backend and plt.get_fignums() == before


def test_plot_draws_into_given_axes_and_refuses_what_it_cannot_draw(result):
    from rig.analysis.drawing import subplots
    fig, axes = subplots(2, 1)
    assert list(result.plot(axes, figure=0)) == list(axes)
    fig, ax = subplots()
    assert result.plot(ax, figure="parameters") is ax
    with pytest.raises(ParameterError, match="gives 1 axes"):
        result.plot(ax, figure=0)                       # gain and phase need two
    with pytest.raises(ParameterError, match="recording = 2 is out of range"):
        result.plot(figure=2)
    with pytest.raises(ParameterError, match="figure = 'bode' is not allowed"):
        result.plot(figure="bode")
    mass = identify([synthetic_recording(MUSCLE, Load.from_paper_units(ke=66, M=300, D=0.5),
                                         duration_s=8, seed=3, noise_fraction=0.05)])
    with pytest.raises(ParameterError, match="no recording gives alpha"):
        mass.plot()                                     # a mass load has no Eq. (8) alpha


def test_repr_is_a_few_lines_with_each_parameter_and_its_interval(result):
    text = repr(result)
    lines = text.splitlines()
    assert lines[0] == "<IdentifyResult freq: answer given, 2 recording(s)"
    assert len(lines) == 7 and "array" not in text
    beta = result.parameters["beta"]
    assert lines[5] == (f"  beta  {beta.value:.4g} [{beta.ci95[0]:.4g}, {beta.ci95[1]:.4g}] "
                        "1/s")


def test_sysid_result_repr_and_plot_without_running_mujoco():
    params = {"ki": Estimate(4903.3, (4890.0, 4916.0)), "kp": Estimate(1961.3, (1950.0, 1972.0)),
              "B": Estimate(88.26, (88.0, 88.5)), "C": Estimate(9.807, None, "held fixed", True),
              "beta": Estimate.null("not identifiable from these loads"),
              "k": Estimate.null("needs beta")}
    res = SysidResult(ok=False, parameters=params, muscle=None,
                      diagnostics={"iterations": 7, "dt_s": 1e-3,
                                   "start": {"ki": 480.0, "kp": 210.0, "B": 9.5, "C": 1000.0,
                                             "beta": 38.0},
                                   "singular_values": list(np.ones(1000))})
    text = repr(res)
    assert text.splitlines()[0] == "<SysidResult: NO answer (see diagnostics), 7 iterations, dt 0.001 s"
    assert len(text.splitlines()) == 7 and "1000" not in text.splitlines()[0]
    assert "C     1000 g (held)" in text                      # 9.807 N is 1000 g weight
    assert "beta  - (not identifiable from these loads)" in text
    ax = res.plot()
    assert type(ax.figure.canvas).__name__ == "FigureCanvasAgg"
    # ki, kp, B with intervals; C held (a marker, no interval); beta and k not drawn
    assert [t.get_text() for t in ax.get_xticklabels()] == ["ki", "kp", "B", "C"]
    assert len(ax.containers) == 3
    # the start of ki, 480 g/mm, against the estimate 4903.3 N/m = 500.0 g/mm: -4 %
    start = [ln for ln in ax.get_lines() if ln.get_label() == "start"][0]
    assert start.get_ydata()[0] == pytest.approx(100 * (480 * 9.80665 / 4903.3 - 1), rel=1e-9)
