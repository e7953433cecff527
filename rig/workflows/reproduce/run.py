"""Simulate a whole protocol in one parallel call and analyse the recordings."""

from __future__ import annotations

from rig.workflows.experiments import (
    load_label,
    response_condition,
    response_result,
    twitch_condition,
    twitch_result,
)
from rig.model.builder import DEFAULT_DT
from rig.model.nonlinearity import LINEAR, Nonlinearity
from rig.model.params import Muscle
from rig.engines import ProgressFn, simulate
from rig.workflows.reproduce.analysis import analyse
from rig.workflows.reproduce.estimate import response_result_any_end, signal_response
from rig.workflows.reproduce.partridge import SLOPE_F_HI_HZ
from rig.workflows.reproduce.protocol import DEFAULT, Protocol, check_protocol, protocol_loads


def run_reproduction(muscle: Muscle, protocol: Protocol = DEFAULT, *, seed: int = 0,
                     dt: float = DEFAULT_DT, integrator: str = "implicitfast",
                     nthread: int | None = None, progress: ProgressFn | None = None,
                     engine: str = "mujoco", nonlinearity: Nonlinearity | None = None) -> dict:
    """Simulate the whole protocol in one parallel call and analyse it.

    Parameters
    ----------
    muscle : Muscle
        The muscle simulated (SI); its parameters are the "truth".
    protocol : Protocol
        :data:`DEFAULT` or :data:`QUICK`.
    seed : int
        Seed of the Poisson trains (condition i uses ``seed + i``).
    dt : float or callable
        Timestep, s, or a function ``dt(load) -> s`` choosing it per condition
        (``rig reproduce --dt auto``: rig.theory.predict.auto_dt).
    integrator : str
        MuJoCo integrator, any that :class:`~rig.engines.Condition` takes
        (``rig reproduce`` offers ``"implicitfast"`` and ``"implicit"``).
    nthread : int, optional
        Rollout threads (default: all cores).
    progress : callable, optional
        ``progress(done, total)``.
    engine : {"mujoco", "lti", "mjx"}
        What steps the model (:func:`rig.engines.mujoco.simulate`); recorded in the
        results' ``protocol``.
    nonlinearity : Nonlinearity, optional
        Variants of the simulated muscle and load (default none); friction acts
        only on the loads with a mass (Nonlinearity.for_load).

    Returns
    -------
    dict
        JSON-ready results (see :func:`rig.workflows.reproduce.analysis.analyse`).
    """
    check_protocol(protocol)
    loads = protocol_loads(protocol)
    step = dt if callable(dt) else (lambda ld: dt)
    nl = LINEAR if nonlinearity is None else nonlinearity
    conds, tags = [], []
    i = 0
    for group in ("sweep", "fig4", "partridge"):
        for ld in loads[group]:
            conds.append(response_condition(muscle, ld, dt=step(ld), duration_s=protocol.duration_s,
                                            rate_hz=protocol.rate_hz, seed=seed + i,
                                            integrator=integrator, name=f"{group} {i}",
                                            nonlinearity=nl.for_load(ld)))
            tags.append(group)
            i += 1
    for ld in loads["fig4"]:
        conds.append(twitch_condition(muscle, ld, dt=step(ld), duration_s=protocol.twitch_duration_s,
                                      integrator=integrator, name="twitch",
                                      nonlinearity=nl.for_load(ld)))
        tags.append("twitch")
    recs = simulate(conds, nthread=nthread, progress=progress, engine=engine)
    by = {g: [r for r, t in zip(recs, tags) if t == g]
          for g in ("sweep", "fig4", "partridge", "twitch")}
    # The linear rig's records end at rest: the full record, as always. A variant's
    # need not (friction holds the load): the estimator is chosen per record.
    respond, part = ((response_result, None) if nl.is_linear else
                     (response_result_any_end, _partridge_estimate))
    sweep = [respond(r, protocol.bins_per_band) for r in by["sweep"]]
    fig4 = [respond(r, protocol.bins_per_band) for r in by["fig4"]]
    twitches = [twitch_result(r) for r in by["twitch"]]
    dts = [c.dt for c in conds]
    res = analyse(muscle, protocol, sweep, fig4, by["partridge"], twitches,
                  seed=seed, dt=min(dts), integrator=integrator, engine=engine, estimate=part)
    res["protocol"]["dt_mode"] = "auto" if callable(dt) else "fixed"
    res["protocol"]["nonlinearity"] = nl.to_dict()
    if not nl.is_linear:
        res["protocol"]["estimators"] = _estimators(sweep, fig4)
    res["protocol"]["dt_s_per_condition"] = [{"condition": c.name, "load": load_label(c.load),
                                              "dt_s": c.dt} for c in conds]
    return res


def _partridge_estimate(rec, y):
    """Partridge's signals under a variant: full record or local polynomial, per signal."""
    return signal_response(rec, y, bins_per_band=1, f_max_hz=SLOPE_F_HI_HZ)


def _estimators(sweep, fig4) -> dict:
    """Which estimator each response of a variant's run used (rig.analysis.response.METHODS)."""
    return {"rule": "full record when the record starts and ends at rest "
                    "(rig.analysis.api.record_at_rest), else the local polynomial method",
            "per_condition": [{"load": load_label(r.recording.load), "method": r.estimate.method}
                              for r in (*sweep, *fig4)]}
