"""The adequacy rule: one verdict from every test identify computes, at one family-wise level.

A real muscle is never the ideal linear one; identify must not answer it as
if it were (issue 21). Every test below asks, in its own way, whether one
linear muscle (Eq. 7, five parameters) describes the recordings within
their noise:

* ``lack_of_fit`` - the joint model against the local polynomial noise
  (:func:`rig.identify.methods.residual.lack_of_fit`);
* ``eq8:<file>`` - each recording's own Eq. (8) fit, the same way;
* ``joint_vs_free`` - the joint model against free per-recording Eq. (8)
  fits (:mod:`.nested`: the rates and G0 must move with the loads as
  Eqs. 9 and 13 say);
* ``shared_beta`` - one beta against one beta per load (:mod:`.shared_beta`);
* ``variants`` - the score test along the nonlinear variants' directions
  (:mod:`.score`: what a bent element adds that no linear parameter takes);
* ``distortion:<experiment>`` - the periodic design's measured nonlinear
  distortion (:mod:`.linearity`; its Holm family-wise p over its bands,
  taken as ``min(1, bands x smallest p)``).

The rule: with K tests performed, a test whose p-value is below
``FAMILY_ALPHA / K`` rejects (Bonferroni), so the chance that a linear
muscle is refused by any of them is at most :data:`FAMILY_ALPHA` whatever
their dependence. A clipped force rejects without a p-value, and its reason
leads (a damaged recording, whatever the tests then say); otherwise the first
rejected test's reason, in words, leads the message.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["FAMILY_ALPHA", "Verdict", "adequacy", "REASONS"]

#: The rule's family-wise false-alarm level: a linear muscle inside the model is refused
#: with at most this probability (measured: docs/identify.md, "The adequacy rule").
FAMILY_ALPHA = 1e-3

#: What a rejection of each kind of test says, in words.
REASONS = {
    "lack_of_fit": "the joint model (Eq. 7 at every load) does not fit within the measured "
                   "noise: a held parameter or a load that is wrong, or a muscle that is not "
                   "the model",
    "eq8": "Eq. (8) does not fit this recording within its noise: the muscle is not linear "
           "under this load, or the recording is damaged",
    "joint_vs_free": "the loads' rates and G0 do not move with ke as one muscle's must "
                     "(Eqs. 9 and 13; the joint model against free per-recording fits): the "
                     "muscle is not linear, or a load is wrong",
    "shared_beta": "one active-state rate does not describe every load: the muscle is not "
                   "linear, or a load is wrong",
    "variants": "the residual follows what a nonlinear element would add (a score test along "
                "the variants' directions; strongest: {strongest}): the muscle is not "
                "linear, or a load is wrong",
    "distortion": "nonlinear distortion measured by the periodic design (its realisations "
                  "differ beyond their noise): the muscle is not linear",
}


@dataclass(frozen=True)
class Verdict:
    """Result of :func:`adequacy`.

    Attributes
    ----------
    rejected : bool
        Some test rejects at its share of the level, or a hard failure.
    reasons : tuple of str
        The rejecting tests' reasons, in words (the first leads the message).
    tests : tuple of dict
        Every test: ``name``, ``p_value`` (None: not tested), ``level`` (its
        Bonferroni share), ``rejected``, ``reason`` (when rejected).
    family_alpha : float
        The level shared by the tests.
    """

    rejected: bool
    reasons: tuple
    tests: tuple
    family_alpha: float

    def to_dict(self) -> dict:
        """JSON form (``diagnostics.adequacy``)."""
        return {"rule": "Bonferroni over the tests performed: a test rejects below "
                        "family_alpha / K (K tests); a clipped force rejects",
                "family_alpha": self.family_alpha, "rejected": self.rejected,
                "reasons": list(self.reasons), "tests": [dict(t) for t in self.tests]}


def adequacy(tests, hard=(), family_alpha: float | None = None) -> Verdict:
    """One verdict from the tests (module doc).

    Parameters
    ----------
    tests : sequence of (str, float or None, str)
        ``(name, p_value, reason)``: the test's name (``kind`` or
        ``kind:detail``), its p-value (None: not performed, not counted) and
        what its rejection means.
    hard : sequence of str
        Failures without a p-value (a clipped force): each rejects.
    family_alpha : float, optional
        The family-wise level (default :data:`FAMILY_ALPHA`).

    Examples
    --------
    >>> v = adequacy([("lack_of_fit", 0.4, "a"), ("shared_beta", 1e-5, "b"),
    ...               ("joint_vs_free", None, "c")])
    >>> v.rejected, v.reasons, v.tests[0]["level"]
    (True, ('b',), 0.0005)
    >>> adequacy([("lack_of_fit", 6e-4, "a"), ("eq8:x", 0.5, "b")]).rejected   # 6e-4 > 5e-4
    False
    """
    if family_alpha is None:
        family_alpha = FAMILY_ALPHA
    done = [t for t in tests if t[1] is not None]
    level = family_alpha / max(1, len(done))
    rows, reasons = [], []
    for name, p, reason in tests:
        row = {"name": name, "p_value": None if p is None else float(p),
               "level": None if p is None else level}
        row["rejected"] = p is not None and float(p) < level
        if row["rejected"]:
            row["reason"] = reason
            reasons.append(reason)
        rows.append(row)
    reasons = list(hard) + reasons          # a damaged force is the most specific diagnosis
    return Verdict(rejected=bool(reasons), reasons=tuple(reasons), tests=tuple(rows),
                   family_alpha=float(family_alpha))
