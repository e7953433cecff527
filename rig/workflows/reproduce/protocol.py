"""The protocol of a reproduction: which experiments are simulated, under which loads.

Paper units in the protocol (g/mm, grams of mass, s, impulses/s); the loads
it gives are SI :class:`rig.model.params.Load` objects.
"""

from __future__ import annotations

from dataclasses import dataclass

from rig.errors import ParameterError
from rig.model.params import Load

#: Figs. 4-5 loads: ke = 66 g/mm and these masses, g.
FIG4_KE_G_PER_MM = 66.0
FIG4_MASSES_G = (40.0, 300.0, 1500.0)


@dataclass(frozen=True)
class Protocol:
    """The set of simulated experiments.

    Attributes
    ----------
    name : str
        ``"default"`` or ``"quick"``.
    springs_g_per_mm : tuple of float
        Fig. 2-3 sweep of external springs, g/mm (ascending; the isometric
        condition is added).
    n_weak : int
        How many of the weakest springs the paper's straight line (Eq. 10)
        uses; ``weak_variants`` lists other counts to show the bias.
    weak_variants : tuple of int
    partridge_ke_g_per_mm : float
        Weak spring of Partridge's experiment, g/mm.
    partridge_masses_g : tuple of float
        Masses, g (largest/smallest >= 28).
    duration_s : float
        Poisson-train length per condition, s (a silent tail follows).
    rate_hz : float
        Mean stimulus rate, impulses/s.
    bins_per_band : int
        DFT bins averaged per estimate (the estimate is exact per bin for a
        noise-free record that ends at rest; few bins keep band-average bias off).
    twitch_duration_s : float
        Twitch record, s.
    """

    name: str
    springs_g_per_mm: tuple
    n_weak: int
    weak_variants: tuple
    partridge_ke_g_per_mm: float
    partridge_masses_g: tuple
    duration_s: float
    rate_hz: float = 20.0
    bins_per_band: int = 2
    twitch_duration_s: float = 1.0


DEFAULT = Protocol(name="default",
                   springs_g_per_mm=(5.0, 10.0, 20.0, 40.0, 66.0, 100.0, 200.0, 400.0, 1000.0,
                                     3000.0),
                   n_weak=5, weak_variants=(3, 4, 5, 6, 7),
                   partridge_ke_g_per_mm=2.0, partridge_masses_g=(50.0, 200.0, 600.0, 1500.0),
                   duration_s=32.0)
QUICK = Protocol(name="quick", springs_g_per_mm=(5.0, 20.0, 66.0, 200.0, 1000.0, 3000.0),
                 n_weak=3, weak_variants=(3, 4), partridge_ke_g_per_mm=2.0,
                 partridge_masses_g=(50.0, 1500.0), duration_s=8.0, bins_per_band=1,
                 twitch_duration_s=1.0)
PROTOCOLS = {"default": DEFAULT, "quick": QUICK}


def protocol_loads(protocol: Protocol) -> dict:
    """The loads of every experiment: ``{"sweep", "fig4", "partridge"}`` lists of Load."""
    sweep = [Load.from_paper_units(ke=k) for k in protocol.springs_g_per_mm] + [Load.isometric()]
    fig4 = [Load.from_paper_units(ke=FIG4_KE_G_PER_MM, M=m) for m in FIG4_MASSES_G]
    part = [Load.from_paper_units(ke=protocol.partridge_ke_g_per_mm, M=m)
            for m in protocol.partridge_masses_g]
    return {"sweep": sweep, "fig4": fig4, "partridge": part}


def check_protocol(protocol: Protocol) -> None:
    """Raise ParameterError for a protocol that cannot give the paper's estimates."""
    k = protocol.springs_g_per_mm
    if len(k) < 4 or any(b <= a for a, b in zip(k, k[1:])):
        raise ParameterError(f"springs_g_per_mm = {k!r}: allowed: at least 4 ascending springs")
    if not 3 <= protocol.n_weak <= len(k) or any(not 3 <= n <= len(k)
                                                  for n in protocol.weak_variants):
        raise ParameterError(f"n_weak = {protocol.n_weak}: allowed: 3 .. {len(k)} weak springs")
    m = protocol.partridge_masses_g
    if len(m) < 2 or max(m) / min(m) < 28.0:
        raise ParameterError(f"partridge_masses_g = {m!r}: allowed: at least 2 masses spanning "
                             "a factor >= 28")
