"""Isovelocity and isotonic protocols (issue 22, part 2) against independent closed forms.

Goldens come from the paper's Eq. (1) worked out here, not from the protocol's
own reference: the isovelocity force at L0 as Hx's step response (the held
start) + rig.theory.lever.force_ramp + force_impulses, written out term by
term; the isotonic velocity from the massless model (B_eff x1' + kp x1 = F_c -
C a(t), x = x1 + F_c/ki, solved by solve_ivp between pulses, the 6-step command
ramp as a step at its centre, docs/lever.md); fv_vmax's law by the same solver
with B_eff = B + C a/vmax (the active force C a (1 + x1'/vmax)).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import rig
import rig.protocols.forcevelocity as fv_module
from rig.engines.lever_fv import recoil_velocity, tetanus_times
from rig.errors import ParameterError
from rig.model.builder import DEFAULT_DT
from rig.model.nonlinearity import Nonlinearity
from rig.protocols import isotonic, isovelocity
from rig.protocols.hill import fit_hill
from rig.theory.closed_form import alpha_isometric
from rig.theory.lever import force_impulses, force_ramp

PLANTARIS = rig.preset("plantaris")
TABLE1 = rig.preset("table1")
DT = DEFAULT_DT
TET = dict(rate_hz=100.0, train_duration_s=0.3)
VELOCITIES = [-0.05, 0.0, 0.05]              # m/s (+-50 mm/s, docs/lever.md's check)


def _step_bound(m):
    return 0.5 * alpha_isometric(m) * DT   # the lever's force error, of the peak (docs/lever.md)


def _isovelocity_golden(m, v, tc, ta, stim):
    """Force at L0: the held start x0 = v (ta - tc) from t = 0 (Hx's step response), the ramp."""
    ki, B = m.ki, m.B
    al = alpha_isometric(m)
    x0 = v * (ta - tc)
    step = x0 * (ki - ki**2 / (B * al) * (1.0 - math.exp(-al * tc)))
    ramp = float(force_ramp(m, v, [tc], t0=ta)[0])
    return step + ramp + float(force_impulses(m, stim, [tc])[0])


@pytest.mark.parametrize("m", [PLANTARIS, TABLE1], ids=["plantaris", "table1"])
def test_isovelocity_linear_force_at_L0_is_the_closed_form(m):
    res = isovelocity(m, velocities_m_per_s=VELOCITIES, **TET)
    stim = tetanus_times(100.0, 0.3)
    gold = np.array([_isovelocity_golden(m, v, res.crossing_time_s, res.ramp_start_s, stim)
                     for v in VELOCITIES])
    peak = max(r.force_N.max() for r in res.runs)
    assert np.max(np.abs(res.force_N - gold)) <= _step_bound(m) * peak
    # the closed-form line: both exact forms of the same algebra, so round-off only
    al = alpha_isometric(m)
    tau, tc = res.crossing_time_s - res.ramp_start_s, res.crossing_time_s
    slope = (-tau * (m.ki - m.ki**2 / (m.B * al) * (1 - math.exp(-al * tc)))
             + m.B * (m.ki / (m.ki + m.kp))**2 * -math.expm1(-al * tau) + m.ki * m.kp /
             (m.ki + m.kp) * tau)
    assert res.slope_N_per_m_per_s == pytest.approx(slope, rel=1e-9)   # round-off
    np.testing.assert_allclose(res.reference_force_N, gold, rtol=1e-9)  # round-off
    # a straight line: the rows' own fit has the closed form's slope within the step error
    assert res.fitted_slope_N_per_m_per_s == pytest.approx(slope, rel=10 * _step_bound(m))
    d = res.to_dict()
    assert [r["velocity_mm_per_s"] for r in d["rows"]] == [-50.0, 0.0, 50.0]
    assert d["law"].startswith("straight line") and d["reference"]["max_rel_difference"] < 1e-3


def _fv_isovelocity_golden(m, vmax, v, tc, ta, stim):
    """solve_ivp of B x1' + kp x1 + C a (1 + x1'/vmax) = ki (x - x1), x the program."""
    def x_of(t):
        return v * (min(max(t, ta), tc + 1.0) - tc)

    y, t0, a = np.array([0.0]), 0.0, 0.0
    for tk in list(stim[stim <= tc]) + [tc]:
        if tk > t0:
            def rhs(t, z, a=a, t0=t0):
                act = a * math.exp(-m.beta * (t - t0))
                return [(m.ki * (x_of(t) - z[0]) - m.kp * z[0] - m.C * act)
                        / (m.B + m.C * act / vmax)]
            y = solve_ivp(rhs, (t0, tk), y, rtol=1e-11, atol=1e-14, max_step=1e-3).y[:, -1]
            a *= math.exp(-m.beta * (tk - t0))
            t0 = tk
        if tk < tc:                                # a pulse: the activation + 1
            a += 1.0
    return m.ki * (x_of(tc) - y[0])


@pytest.mark.slow
def test_isovelocity_fv_vmax_steepens_the_line_as_its_law_says():
    m, vmax = PLANTARIS, 0.2
    nl = Nonlinearity(fv_vmax=vmax)
    res = isovelocity(m, velocities_m_per_s=VELOCITIES, nonlinearity=nl, **TET)
    lin = isovelocity(m, velocities_m_per_s=VELOCITIES, **TET)
    stim = tetanus_times(100.0, 0.3)
    gold = np.array([_fv_isovelocity_golden(m, vmax, v, res.crossing_time_s, res.ramp_start_s,
                                            stim) for v in VELOCITIES])
    # the step error bound as the linear lever's, at the stiffer alpha of B alone (B_eff > B)
    assert np.max(np.abs(res.force_N - gold)) <= _step_bound(m) * np.max(gold)
    assert res.reference_force_N is None and res.to_dict()["law"].startswith("affine")
    assert res.fitted_slope_N_per_m_per_s > 2.0 * lin.fitted_slope_N_per_m_per_s


def _massless_velocity(m, clamp, tr, window, vmax=math.inf, rate=100.0, T=0.3):
    """The release velocity of the massless model (module docstring), on the rig's grid.

    Isometric (x = 0, F = -ki x1) until the command's step at ts = tr + 2.5 dt, then the
    clamp; B_eff = B + C a/vmax throughout (B for the linear muscle).
    """
    stim = tetanus_times(rate, T)
    ts = tr + 2.5 * DT
    n_after = int(round((window[1] + 1e-3) / DT))
    grid = tr + np.arange(n_after + 1) * DT
    x = np.zeros(grid.size)
    edges = sorted(set([0.0, ts, grid[-1] + DT] + [s for s in stim if s <= grid[-1]]))
    y, a = np.array([0.0]), 0.0
    for t0, t1 in zip(edges[:-1], edges[1:]):
        if t0 in stim:
            a += 1.0
        released = t0 >= ts

        def rhs(t, z, a=a, t0=t0, released=released):
            act = a * math.exp(-m.beta * (t - t0))
            F = clamp if released else -m.ki * z[0]
            return [(F - m.kp * z[0] - m.C * act) / (m.B + m.C * act / vmax)]
        sol = solve_ivp(rhs, (t0, t1), y, rtol=1e-11, atol=1e-15, dense_output=True,
                        max_step=1e-3)
        sel = (grid >= t0) & (grid < t1) & (grid >= ts)
        if sel.any():
            x[sel] = sol.sol(grid[sel])[0] + clamp / m.ki
        y, a = sol.y[:, -1], a * math.exp(-m.beta * (t1 - t0))
    full = np.concatenate([np.zeros(int(round(tr / DT))), x])
    return recoil_velocity(full, DT, int(round(tr / DT)), window)


@pytest.mark.parametrize("m", [PLANTARIS, TABLE1], ids=["plantaris", "table1"])
def test_isotonic_linear_velocity_is_the_massless_model(m):
    res = isotonic(m, fractions=[0.0, 0.5, 1.0], release_time_s=0.2, **TET)
    gold = [_massless_velocity(m, F, 0.2, res.velocity_window_s) for F in res.force_N]
    scale = abs(gold[0])                              # the release-to-zero velocity
    # docs/lever.md measured 3.2e-4 of it; alpha_iso dt/2 (7.6e-4 plantaris) bounds it
    assert np.max(np.abs(res.velocity_m_per_s - gold)) <= _step_bound(m) * scale
    assert res.hill is None and "straight line" in res.hill_reason
    d = res.to_dict()
    assert [r["force_mN"] for r in d["rows"]][0] == 0.0 and d["hill"] is None


@pytest.mark.slow
def test_isotonic_fv_vmax_slows_the_release_as_its_law_says():
    m, vmax = PLANTARIS, 0.2
    nl = Nonlinearity(fv_vmax=vmax)
    res = isotonic(m, fractions=[0.0, 0.5, 1.0], release_time_s=0.2, nonlinearity=nl, **TET)
    gold = [_massless_velocity(m, F, 0.2, res.velocity_window_s, vmax=vmax)
            for F in res.force_N]
    assert np.max(np.abs(res.velocity_m_per_s - gold)) <= _step_bound(m) * abs(gold[0])
    lin = isotonic(m, fractions=[0.0, 0.5, 1.0], release_time_s=0.2, **TET)
    assert abs(res.velocity_m_per_s[0]) < 0.5 * abs(lin.velocity_m_per_s[0])
    # the affine law (B + C a/vmax) keeps the curve a line below vmax: no hyperbola
    assert res.hill is None and "straight line" in res.hill_reason


def test_hill_fit_recovers_a_hyperbola():
    a, b, F0 = 0.25, 0.08, 1.0                      # N, m/s, N: Hill's own shape
    F = np.linspace(0.0, 0.9, 7)
    u = b * (F0 - F) / (F + a)
    hill, reason = fit_hill(F, -u, F0, Nonlinearity(fv_vmax=1.0))
    assert reason is None
    assert hill.a_N == pytest.approx(a, rel=1e-6) and hill.b_m_per_s == pytest.approx(b, rel=1e-6)
    assert hill.vmax_m_per_s == pytest.approx(b * F0 / a, rel=1e-6)   # exact data: solver tol
    none, why = fit_hill(F, -u, F0, Nonlinearity())
    assert none is None and "linear dashpot" in why


def _no_run(monkeypatch):
    def boom(*a, **k):
        raise AssertionError("ran")
    monkeypatch.setattr(fv_module, "run_lever", boom)
    monkeypatch.setattr(fv_module, "run_isotonic", boom)


@pytest.mark.parametrize("kw, match", [
    (dict(velocities_m_per_s=[]), "empty"),
    (dict(velocities_m_per_s=[0.01, -0.01]), "not strictly increasing"),
    (dict(velocities_m_per_s=[-0.05, 0.0], rate_hz=0.0), "rate_hz"),
    (dict(velocities_m_per_s=[-0.05, 0.0], rate_hz=1e5), "step rate"),
    (dict(velocities_m_per_s=[-1.0, 0.0]), "lever's range|allowed: \\|x\\|"),
    (dict(velocities_m_per_s=[0.0, 0.01], crossing_time_s=0.100001), "step grid"),
    (dict(velocities_m_per_s=[0.0, 0.01], nonlinearity=Nonlinearity(friction=0.01)),
     "friction"),
])
def test_isovelocity_refused_before_work(monkeypatch, kw, match):
    _no_run(monkeypatch)
    with pytest.raises(ParameterError, match=match):
        isovelocity(PLANTARIS, **(TET | kw))


def test_isovelocity_polynomial_past_its_sign_names_the_velocities(monkeypatch):
    _no_run(monkeypatch)
    kp3 = -PLANTARIS.kp / 0.2e-3**2              # kp + kp3 z^2 < 0 beyond |x1| = 0.2 mm
    with pytest.raises(ParameterError, match="velocities_m_per_s.*loses its sign") as info:
        isovelocity(PLANTARIS, velocities_m_per_s=[-0.05, 0.0],
                    nonlinearity=Nonlinearity(kp3=kp3), **TET)
    assert "velocities_m_per_s" in info.value.arguments


@pytest.mark.parametrize("kw, match", [
    (dict(), "exactly one"),
    (dict(fractions=[0.5], forces_N=[1.0]), "exactly one"),
    (dict(fractions=[0.5, 1.2]), "fractions = 1.2"),
    (dict(fractions=[0.5, 0.2]), "not strictly increasing"),
    (dict(forces_N=[-1.0]), "forces_N = -1"),
    (dict(forces_N=[100.0]), "isometric force"),
    (dict(fractions=[0.5], rate_hz=-5.0), "rate_hz"),
    (dict(fractions=[0.5], nonlinearity=Nonlinearity(kp3=1e9)), "kp3"),
])
def test_isotonic_refused_before_work(monkeypatch, kw, match):
    _no_run(monkeypatch)
    with pytest.raises(ParameterError, match=match):
        isotonic(PLANTARIS, release_time_s=0.2, **(TET | kw))


def test_figures_draw():
    iv = isovelocity(PLANTARIS, velocities_m_per_s=[-0.02, 0.02], rate_hz=100.0,
                     train_duration_s=0.1)
    it = isotonic(PLANTARIS, fractions=[0.0, 0.5], rate_hz=100.0, train_duration_s=0.1,
                  release_time_s=0.08)
    for res in (iv, it):
        ax = res.plot()
        assert ax.lines and ax.get_ylabel()
