"""Helpers shared by the analyses of a reproduction: keys, relative errors, the truth."""

from __future__ import annotations

from rig.theory import closed_form as cf
from rig.model import units
from rig.model.params import Muscle


def mass_key(mass_g: float) -> str:
    """JSON key of a mass in grams (``"300"``, ``"1500"``)."""
    return f"{mass_g:g}"


def rel(value, ref):
    """value/ref - 1, or None where either is missing or ref is 0."""
    if value is None or ref is None or ref == 0:
        return None
    return float(value / ref - 1.0)


def truth(muscle: Muscle) -> dict:
    """The simulated muscle in the paper's units, beside the derived k and alpha_iso.

    ``ki``, ``kp`` (g/mm), ``B`` (g*s/mm), ``C`` (g) and ``beta`` (1/s) carry
    the paper's names; the same values stand beside them with the unit in the
    key (``ki_g_per_mm``, ...), which the analyses and the report read, and in
    SI under ``si``.
    """
    p = muscle.to_paper_units()
    k = cf.k_effective(muscle)
    return {"ki": p["ki"], "kp": p["kp"], "B": p["B"], "C": p["C"], "beta": p["beta"],
            "ki_g_per_mm": p["ki"], "kp_g_per_mm": p["kp"], "B_g_s_per_mm": p["B"],
            "C_g": p["C"], "beta_per_s": p["beta"],
            "k_g_per_mm": units.stiffness_from_si(k),
            "alpha_isometric_per_s": cf.alpha_isometric(muscle),
            "si": {"ki_N_per_m": muscle.ki, "kp_N_per_m": muscle.kp, "B_N_s_per_m": muscle.B,
                   "C_N": muscle.C, "beta_per_s": muscle.beta, "k_N_per_m": k}}
