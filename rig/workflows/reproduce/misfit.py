"""Does the linear model fit a run of the open-questions study? ``rig identify``'s lack-of-fit test.

For one run of :mod:`rig.workflows.reproduce.open_questions` (the control or
a candidate at one strength), the run's recordings (its elastic sweep and
Fig. 4's inertial loads) are given white measurement noise and put to
``rig identify`` (the frequency method, :func:`rig.identify.identify`) with
``allow_misfit``: the misfit that would be its exit 1 is reported as a
p-value instead of stopping the study. A small p-value says the linear
model (Eq. 7 with one set of parameters for every load) cannot explain
these recordings within their noise; a large one says the variant's
nonlinearity is not visible at this noise, so a lab fitting the linear
model would have had no warning of the bias the study measures.

Why noise: the study's recordings are noise-free, and the test compares the
model's residual with the local polynomial estimate of the noise; without
noise that estimate is the rig's own step error and the linear control
itself is rejected. :data:`MISFIT_NOISE_FRACTION` is the rig's smallest
noise at which the test holds its level on the linear rig (the one percent
rule of ``--noise``). The noise of each recording is seeded by the train's
seed and the load (:func:`rig.workflows.experiments.add_noise`), so every run
gets the same noise on the same load (common random numbers, as the trains).

Units: SI inside; the JSON's parameters in paper units (g/mm, g*s/mm, g, 1/s).
"""

from __future__ import annotations

from rig.identify import identify
from rig.identify.adequacy.checks import LACK_OF_FIT_ALPHA
from rig.workflows.experiments import add_noise, load_label

#: Measurement noise for the test, a fraction of the force's sd over the train: 1 %, the
#: smallest at which the test holds its level on the linear rig (below it the rig's own
#: step error is seen as misfit; docs/identify.md).
MISFIT_NOISE_FRACTION = 0.01
_NAMES = (("ki", "ki_g_per_mm"), ("kp", "kp_g_per_mm"), ("B", "B_g_s_per_mm"), ("C", "C_g"),
          ("beta", "beta_per_s"))


def lack_of_fit_of_run(recordings, seeds) -> dict:
    """The lack-of-fit test of the linear model on one run's recordings.

    Parameters
    ----------
    recordings : sequence of Recording
        The run's noise-free recordings (sweep and Fig. 4 loads).
    seeds : sequence of int
        The seed of each recording's train (its noise is seeded by it and
        the load).

    Returns
    -------
    dict
        JSON-ready: ``p_value`` (the joint model's, or where the joint fit
        did not converge the Eq. (8) fits' together, as ``tested`` says;
        None when no test could be made, with ``reason``), ``statistic``,
        ``dof``, ``rejected`` (identify's misfit rule: any of its fits below
        ``alpha``), ``identify_ok`` (an answer at all: False also when the
        joint fit did not converge), ``warned`` (either: the exit 1 a lab
        would get without ``--allow-misfit``), ``joint_converged``,
        ``alpha``, ``noise_fraction``, ``n_recordings``, ``per_recording_p``
        (by load; None for an inertial load, which has no Eq. 8 fit),
        ``parameters`` (identify's answer, paper units, or None) and
        ``method``.
    """
    noisy = [add_noise(r, MISFIT_NOISE_FRACTION, s) for r, s in zip(recordings, seeds)]
    base = {"method": "rig identify --method freq --allow-misfit", "alpha": LACK_OF_FIT_ALPHA,
            "noise_fraction": MISFIT_NOISE_FRACTION, "n_recordings": len(noisy)}
    res = identify(noisy, method="freq", allow_misfit=True, nthread=1)
    d = res.to_dict()
    lof = d["diagnostics"].get("lack_of_fit")
    per = res.methods["freq"].diagnostics["per_recording"]
    per_p = {load_label(r.load): (None if e.get("lack_of_fit") is None
                                 else e["lack_of_fit"]["p_value"])
             for r, e in zip(recordings, per)}
    params = d.get("parameters") or {}
    ident = {q: (params.get(key) or {}).get("value") for q, key in _NAMES}
    joint = res.methods["freq"].diagnostics.get("joint") or {}
    converged = bool(joint.get("converged"))
    rejected = bool(d["diagnostics"].get("misfit_rejected"))
    base.update({"identify_ok": bool(res.ok), "joint_converged": converged,
                 "rejected": rejected, "warned": rejected or not res.ok,
                 "messages": list(d["diagnostics"]["messages"]),
                 "tested": ("the joint model (Eq. 7 at every load) and each recording's Eq. (8) "
                            "fit" if converged else "each elastic or isometric recording's "
                            "Eq. (8) fit only (the joint fit did not converge; the inertial "
                            "loads are not tested)")})
    if lof is None:
        return {**base, "p_value": None, "statistic": None, "dof": None,
                "reason": "identify made no fit to test: " + ("; ".join(
                    d["diagnostics"]["messages"]) or "no reason given"),
                "per_recording_p": per_p, "parameters": ident}
    return {**base, "p_value": lof["p_value"], "statistic": lof["statistic"],
            "dof": lof["dof"], "per_recording_p": per_p, "parameters": ident}


__all__ = ["MISFIT_NOISE_FRACTION", "lack_of_fit_of_run"]
