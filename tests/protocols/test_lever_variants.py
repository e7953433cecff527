"""The muscle's variants under the lever (rig.protocols.lever_run) against Eq. (1) by solve_ivp.

Eq. (1) with x imposed and the variants' laws (docs/nonlinear-variants.md), written
out here: the series spring Fs(x2) = ki x2 + ki2 x2^2 + ki3 x2^3 with x2 = x - x1,
the parallel one Fp(x1) = kp x1 + kp2 x1^2 + kp3 x1^3, the dashpot B x1', and the
active state a (C a the force) that each pulse raises by 1, to at most act_max:

    B x1' = Fs(x - x1) - Fp(x1) - C a(t),      F = Fs(x - x1) at the lever.

Integrated piece by piece between pulses (DOP853, rtol 1e-11), massless, as the
paper's model; the engine adds the node mass m1 = (ki + kp) dt^2. Pulses sit on the
step grid (25 Hz cycles, 4 ms offsets), so the only difference is the step's:
within alpha_eff dt/2 of the peak, alpha_eff = (max Fs' + max Fp')/B over the range
reached (the node's fastest rate, the linear case's alpha_iso).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import rig
from rig.model.builder import DEFAULT_DT
from rig.model.nonlinearity import Nonlinearity
from rig.protocols import workloop

PLANTARIS = rig.preset("plantaris")
F_HZ, A_M = 25.0, 1e-3


def eq1_variants(m, nl, t_eval, x_of_t, pulses):
    Fs = lambda e: m.ki * e + nl.ki2 * e**2 + nl.ki3 * e**3          # noqa: E731
    Fp = lambda e: m.kp * e + nl.kp2 * e**2 + nl.kp3 * e**3          # noqa: E731
    edges = np.concatenate([[t_eval[0]], np.sort(pulses), [t_eval[-1]]])
    x1, a = 0.0, 0.0
    out = np.empty_like(t_eval)
    for k in range(edges.size - 1):
        lo, hi = edges[k], edges[k + 1]
        if k:                                         # a pulse at lo
            a = min(a + 1.0, nl.act_max)
        a_lo = a

        def rhs(t, y, a_lo=a_lo, lo=lo):
            act = a_lo * math.exp(-m.beta * (t - lo))
            return [(Fs(x_of_t(t) - y[0]) - Fp(y[0]) - m.C * act) / m.B]

        sel = (t_eval >= lo) & (t_eval < hi) if k < edges.size - 2 else (t_eval >= lo)
        if hi > lo:
            sol = solve_ivp(rhs, (lo, hi), [x1], method="DOP853", rtol=1e-11, atol=1e-15,
                            t_eval=t_eval[sel], dense_output=True)
            out[sel] = Fs(x_of_t(t_eval[sel]) - sol.y[0])
            x1 = float(sol.sol(hi)[0])
        a *= math.exp(-m.beta * (hi - lo))
    return out, Fs, Fp


@pytest.mark.parametrize("nl", [
    Nonlinearity.from_paper_units(kp3=50.0),       # the docs' stiffening parallel spring
    Nonlinearity(ki3=1e9),                          # a stiffening series spring (N/m^3)
    Nonlinearity(act_max=1.5),                      # saturation: 3 pulses capped at 1.5
], ids=["kp3", "ki3", "act_max"])
def test_variant_work_loop_matches_eq1(nl):
    res = workloop(PLANTARIS, cycle_frequency_hz=F_HZ, amplitude_m=A_M, cycles=1,
                   stim_offset_s=0.004, stim_rate_hz=250.0, pulses=3, nonlinearity=nl)
    w = 2 * math.pi * F_HZ
    x_of_t = lambda t: A_M * np.sin(w * np.asarray(t))     # noqa: E731
    ref, Fs, Fp = eq1_variants(PLANTARIS, nl, res.time_s, x_of_t, res.stimulus_times_s)
    x1 = res.recording.x1_m                     # the ranges the engine's run reached
    x2 = res.x_m - x1
    tangent = lambda f, z: np.max(np.abs(np.gradient(f(z), z)))        # noqa: E731
    zs2 = np.linspace(x2.min(), x2.max(), 2001)
    zs1 = np.linspace(x1.min(), x1.max(), 2001)
    alpha_eff = (tangent(Fs, zs2) + tangent(Fp, zs1)) / PLANTARIS.B
    err = np.max(np.abs(res.force_N - ref)) / np.max(np.abs(ref))
    assert err <= alpha_eff * DEFAULT_DT / 2, (err, alpha_eff * DEFAULT_DT / 2)
