"""The isotonic quick release with the active-state variants (run_isotonic(nonlinearity=)).

Independent checks: the length-mode part (x held at 0 until the release) is
Eq. (1) with x imposed and the variants' laws, rig.theory.reference's
solve_imposed_length (LSODA between pulses, the active state in closed form,
a <- min(a + 1, act_max)); the release velocity is the massless model after
the command's step (B x1' + kp x1 = F_c - C a (1 + x1'/vmax), x = x1 + F_c/ki,
solved here by solve_ivp between pulses, the 6-step command ramp as a step at
its centre, docs/lever.md). Both within the lever's step error, alpha_iso dt/2
of the scale (docs/lever.md's bound; B_eff = B + C a/vmax > B only slows the
node). A variant that never acts (act_max far above the activation reached)
leaves the run bit for bit the linear muscle's: the variant levers are the
linear ones plus the variant.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import rig
from rig.engines.lever_fv import check_isotonic_variants, recoil_velocity, run_isotonic, \
    tetanus_times
from rig.errors import ParameterError
from rig.model.builder import DEFAULT_DT
from rig.model.nonlinearity import Nonlinearity
from rig.theory.closed_form import alpha_isometric
from rig.theory.reference import solve_imposed_length

PLANTARIS = rig.preset("plantaris")
DT = DEFAULT_DT
ISO = dict(rate_hz=100.0, train_duration_s=0.1, release_time_s=0.08)
BOTH = Nonlinearity(fv_vmax=0.2, act_max=1.5)       # m/s; 1.5 pulses' activation


def _bound(m):
    return 0.5 * alpha_isometric(m) * DT          # the lever's step error, of the scale


def test_a_variant_that_never_acts_is_the_linear_run_bit_for_bit():
    lin = run_isotonic(PLANTARIS, clamp_fraction=0.5, **ISO)
    idle = run_isotonic(PLANTARIS, clamp_fraction=0.5, nonlinearity=Nonlinearity(act_max=1e6),
                        **ISO)
    for name in ("x_m", "x1_m", "force_N", "active_N"):
        assert np.array_equal(getattr(lin, name), getattr(idle, name)), name
    assert lin.velocity_m_per_s == idle.velocity_m_per_s
    none = run_isotonic(PLANTARIS, clamp_fraction=0.5, nonlinearity=Nonlinearity(), **ISO)
    assert np.array_equal(none.force_N, lin.force_N)


def test_the_held_part_is_the_imposed_length_reference():
    res = run_isotonic(PLANTARIS, clamp_fraction=0.5, nonlinearity=BOTH, **ISO)
    r = res.release_step
    t = res.time_s[:r]
    ref = solve_imposed_length(PLANTARIS, lambda s: 0.0, tetanus_times(100.0, 0.1), t, BOTH)
    scale = np.max(np.abs(ref.f_N))
    assert np.max(np.abs(res.force_N[:r] - ref.f_N)) <= _bound(PLANTARIS) * scale
    lin = solve_imposed_length(PLANTARIS, lambda s: 0.0, tetanus_times(100.0, 0.1), t)
    assert np.max(np.abs(lin.f_N)) > 1.2 * scale     # the variants act: not the linear force


def _massless_velocity(m, nl, clamp, tr, window, rate=100.0, T=0.1):
    """The release velocity of the massless model (module docstring) on the rig's grid."""
    stim = [s for s in tetanus_times(rate, T)]
    ts = tr + 2.5 * DT                              # the 6-step ramp's centre
    grid = tr + np.arange(int(round((window[1] + 1e-3) / DT)) + 1) * DT
    x = np.zeros(grid.size)
    edges = sorted(set([0.0, ts, grid[-1] + DT] + [s for s in stim if s <= grid[-1]]))
    y, a = np.array([0.0]), 0.0
    for t0, t1 in zip(edges[:-1], edges[1:]):
        if t0 in stim:
            a = min(a + 1.0, nl.act_max)
        released = t0 >= ts

        def rhs(t, z, a=a, t0=t0, released=released):
            act = a * math.exp(-m.beta * (t - t0))
            F = clamp if released else -m.ki * z[0]
            return [(F - m.kp * z[0] - m.C * act) / (m.B + m.C * act / nl.fv_vmax)]
        sol = solve_ivp(rhs, (t0, t1), y, rtol=1e-11, atol=1e-15, dense_output=True,
                        max_step=1e-3)
        sel = (grid >= t0) & (grid < t1) & (grid >= ts)
        if sel.any():
            x[sel] = sol.sol(grid[sel])[0] + clamp / m.ki
        y, a = sol.y[:, -1], a * math.exp(-m.beta * (t1 - t0))
    full = np.concatenate([np.zeros(int(round(tr / DT))), x])
    return recoil_velocity(full, DT, int(round(tr / DT)), window)


@pytest.mark.parametrize("fraction", [0.0, 0.5])
def test_the_release_velocity_is_the_massless_models(fraction):
    res = run_isotonic(PLANTARIS, clamp_fraction=fraction, nonlinearity=BOTH, **ISO)
    gold = _massless_velocity(PLANTARIS, BOTH, res.clamp_force_N, 0.08, res.velocity_window_s)
    scale = abs(_massless_velocity(PLANTARIS, BOTH, 0.0, 0.08, res.velocity_window_s))
    assert abs(res.velocity_m_per_s - gold) <= _bound(PLANTARIS) * scale


@pytest.mark.parametrize("nl, names", [
    (Nonlinearity(kp3=1e9), ("kp3",)),
    (Nonlinearity(ki2=1e5, B3=1.0), ("ki2", "B3")),
    (Nonlinearity(friction=0.01), ("friction",)),
])
def test_the_others_are_refused_before_work(monkeypatch, nl, names):
    import rig.engines.lever_fv as mod

    def boom(*a, **k):
        raise AssertionError("built")
    monkeypatch.setattr(mod, "build_lever", boom)
    with pytest.raises(ParameterError, match="under the isotonic clamp") as info:
        run_isotonic(PLANTARIS, clamp_fraction=0.5, nonlinearity=nl, **ISO)
    assert set(info.value.arguments) == set(names)
    with pytest.raises(ParameterError, match="not a Nonlinearity"):
        check_isotonic_variants("fv_vmax=0.2")


def test_a_small_vmax_holds_the_unloaded_shortening_below_it():
    # the law's speed u = (C a + kp x1)/(B + C a/vmax) < vmax while x1 < 0 (shortened), so the
    # run passes its range check after the run; the linear muscle shortens far faster
    vmax = 0.005                                                    # m/s
    res = run_isotonic(PLANTARIS, clamp_fraction=0.0, nonlinearity=Nonlinearity(fv_vmax=vmax),
                       **ISO)
    lin = run_isotonic(PLANTARIS, clamp_fraction=0.0, **ISO)
    assert 0.0 < -res.velocity_m_per_s < vmax < -lin.velocity_m_per_s
