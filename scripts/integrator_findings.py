"""Measure what rig.theory.discrete_map cannot write down, and the node-mass stability margins.

    python scripts/integrator_findings.py [--json FILE]

Prints (and optionally writes as JSON):

1. MuJoCo's ``discrete`` integrator (MuJoCo >= 4.0) on the rig's network: how
   far one step is from linear in the state (superposition defect), how far
   it is from its documented update (M + h D + h^2 K) dv = h (f - h K v),
   and its twitch error against Eq. (7) beside implicitfast's, same masses.
2. RK4 with filterexact: the activation after one step of a twitch against
   the exact e^{-beta dt} and against the hand-derived
   1 - (1 - e^{-z})(1 - z/2 + z^2/6 - z^3/24), z = beta dt.
3. The node-mass stability bounds (rig.theory.discrete_stability.min_stable_node_mass)
   beside the rule's masses (rig.model.builder.node_masses) for euler and rk4.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import mujoco
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from rig.theory import closed_form as cf
from rig.theory import discrete_map as dm
from rig.model import builder as rm
from rig.theory.discrete_stability import min_stable_node_mass
from rig.model.params import Load, Muscle, preset

STIFF_FAST = Muscle.from_paper_units(ki=500.0, kp=200.0, B=9.0, C=1000.0, beta=40.0)


def _model(muscle, load, dt, integrator_enum, masses):
    spec = rm.build_spec(muscle, load, dt, "implicitfast")
    spec.option.integrator = integrator_enum
    spec.body("contractile_node").mass = masses[0]
    if not load.is_isometric:
        spec.body("load").mass = masses[1]
    return spec.compile()


def _step(m, d, z, n):
    mujoco.mj_resetData(m, d)
    d.qpos[:] = z[:n]
    d.qvel[:] = z[n:2 * n]
    d.act[0] = z[-1]
    mujoco.mj_step(m, d)
    return np.concatenate([d.qpos, d.qvel, d.act])


def _twitch(m, muscle, load, nsteps):
    d = mujoco.MjData(m)
    d.act[0] = 1.0
    g = np.empty(nsteps)
    for k in range(nsteps):
        g[k] = -muscle.ki * d.qpos[0] if load.is_isometric else -load.ke * d.qpos[1]
        mujoco.mj_step(m, d)
    return g


def discrete_findings(dt: float = 1e-4, duration_s: float = 0.3) -> list[dict]:
    if not hasattr(mujoco.mjtIntegrator, "mjINT_DISCRETE"):
        return []
    out = []
    cases = [("plantaris isometric", preset("plantaris"), Load.isometric()),
             ("plantaris ke=66", preset("plantaris"), Load.from_paper_units(ke=66.0)),
             ("plantaris ke=1000", preset("plantaris"), Load.from_paper_units(ke=1000.0)),
             ("stiff fast ke=3000 M=20g", STIFF_FAST, Load.from_paper_units(ke=3000.0, M=20.0))]
    for name, mu, ld in cases:
        nm = rm.node_masses(mu, ld, dt, "implicitfast")
        masses = (nm.m1, 0.0 if ld.is_isometric else nm.m2)
        m = _model(mu, ld, dt, mujoco.mjtIntegrator.mjINT_DISCRETE, masses)
        d = mujoco.MjData(m)
        n = m.nq
        scale = np.array([1e-3] * n + [1e-2] * n + [1.0])
        cols = [_step(m, d, s * e, n) / s for s, e in zip(scale, np.eye(2 * n + 1))]
        E = np.column_stack(cols)
        z = np.random.default_rng(0).standard_normal(2 * n + 1) * scale
        lin = float(np.max(np.abs(_step(m, d, z, n) - E @ z)) / np.max(np.abs(E @ z)))
        net = dm.network(mu, ld, masses)
        K, D, M = net.stiffness, net.damping, net.mass
        force = np.hstack([-K, -D, net.actuator[:, None]])
        shift = np.hstack([0 * K, -dt * K, 0 * net.actuator[:, None]])
        doc = np.linalg.solve(M + dt * D + dt * dt * K, force + shift)
        measured = (E[n:2 * n] - np.hstack([0 * K, np.eye(n), 0 * net.actuator[:, None]])) / dt
        doc_dev = float(np.max(np.abs(measured - doc) / np.maximum(np.abs(doc), 1e-300)))
        nsteps = int(round(duration_s / dt))
        t = np.arange(nsteps) * dt
        g7 = cf.twitch(mu, ld, t)
        peak = float(np.max(np.abs(g7)))
        g_disc = _twitch(m, mu, ld, nsteps)
        g_if = _twitch(_model(mu, ld, dt, mujoco.mjtIntegrator.mjINT_IMPLICITFAST, masses),
                       mu, ld, nsteps)
        out.append({"case": name, "dt_s": dt, "superposition_defect": lin,
                    "max_rel_deviation_from_documented_update": doc_dev,
                    "twitch_error_discrete": float(np.max(np.abs(g_disc - g7)) / peak),
                    "twitch_error_implicitfast": float(np.max(np.abs(g_if - g7)) / peak)})
    return out


def rk4_activation_findings() -> list[dict]:
    out = []
    mu = preset("plantaris")
    for dt in (1e-3, 1e-4, 2e-5):
        z = mu.beta * dt
        hand = 1.0 - (-math.expm1(-z)) * (1 - z / 2 + z * z / 6 - z ** 3 / 24)
        r = rm.build(mu, Load.isometric(), dt, "rk4")
        d = mujoco.MjData(r.model)
        d.act[0] = 1.0
        mujoco.mj_step(r.model, d)
        engine = float(d.act[0])
        # effective decay rate of the activation, and its error vs beta
        beta_eff = -math.log(engine) / dt
        out.append({"dt_s": dt, "act_after_one_step_engine": engine, "hand_derived": hand,
                    "exact_exp": math.exp(-z), "beta_eff_rel_error": beta_eff / mu.beta - 1.0})
    return out


def stability_findings() -> list[dict]:
    out = []
    mu = preset("plantaris")
    k, c = mu.ki + mu.kp, mu.B
    for integ in ("euler", "rk4"):
        for dt in (1e-3, 1e-4, 1e-5):
            bound = min_stable_node_mass(k, c, dt, integ)
            rule = rm.node_masses(mu, Load.isometric(), dt, integ).m1
            out.append({"integrator": integ, "dt_s": dt, "min_stable_m1_kg": bound,
                        "rule_m1_kg": rule, "margin": rule / bound})
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--json", help="also write the numbers to this file")
    a = p.parse_args(argv)
    res = {"mujoco_version": mujoco.__version__, "discrete": discrete_findings(),
           "rk4_filterexact_activation": rk4_activation_findings(),
           "node_mass_stability_plantaris_isometric": stability_findings()}
    print(f"MuJoCo {res['mujoco_version']}")
    print("\n1. integrator 'discrete' (dt = 1e-4 s, rig's implicitfast node masses)")
    for r in res["discrete"]:
        print(f"  {r['case']:26s} superposition defect {r['superposition_defect']:.2e}, "
              f"max deviation from the documented update {r['max_rel_deviation_from_documented_update']:.2e}, "
              f"twitch error {100 * r['twitch_error_discrete']:.3g} % "
              f"(implicitfast {100 * r['twitch_error_implicitfast']:.3g} %)")
    print("\n2. RK4 + filterexact: activation after one step of a twitch (plantaris, beta 13.05/s)")
    for r in res["rk4_filterexact_activation"]:
        print(f"  dt {r['dt_s']:g}: engine {r['act_after_one_step_engine']:.15f}, hand "
              f"{r['hand_derived']:.15f}, exact exp {r['exact_exp']:.15f}; effective beta "
              f"{100 * r['beta_eff_rel_error']:+.3g} %")
    print("\n3. node 1 (plantaris isometric): lightest stable mass vs the rule's mass")
    for r in res["node_mass_stability_plantaris_isometric"]:
        print(f"  {r['integrator']:5s} dt {r['dt_s']:g}: bound {r['min_stable_m1_kg']:.4g} kg, "
              f"rule {r['rule_m1_kg']:.4g} kg (x{r['margin']:.3g})")
    if a.json:
        Path(a.json).write_text(json.dumps(res, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
