#!/usr/bin/env python3
"""The README's figure: a twitch simulated by MuJoCo against the paper's Eq. (7).

Plantaris pulling 300 g on a 66 g/mm spring (the paper's Figs. 4-5), at the
default step, drawn from the rig's public API (``rig.preset``, ``rig.Load``,
``rig.twitch``) on a matplotlib ``Figure`` (no pyplot, no backend change).

Usage::

    python scripts/readme_figure.py [--out docs/images/twitch.png]

``docs/images/twitch.png`` is committed (the README shows it);
``scripts/docs.sh`` draws ``docs/_static/twitch.png`` at every docs build.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

import rig
from rig.model.units import force_from_si  # N -> g weight, the one converter

KE_G_PER_MM, M_G = 66.0, 300.0
DURATION_S = 0.4


def draw(out: Path) -> dict:
    """Simulate, draw and write ``out``; return the numbers printed in the figure."""
    muscle = rig.preset("plantaris")
    load = rig.Load.from_paper_units(ke=KE_G_PER_MM, M=M_G)
    tw = rig.twitch(muscle, load, duration_s=DURATION_S)
    t_ms = 1e3 * tw.recording.time_s
    sim_g = force_from_si(tw.recording.g_N)
    eq7_g = force_from_si(tw.force_closed_form_N)

    fig = Figure(figsize=(7.2, 3.0), dpi=100, layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    ax.plot(t_ms, eq7_g, color="#9ecae1", lw=5, label="Eq. (7), closed form")
    ax.plot(t_ms, sim_g, color="#08306b", lw=1.2, ls="--", label="MuJoCo (rig.twitch)")
    ax.axhline(0.0, color="0.7", lw=0.6)
    ax.set_xlabel("time after the stimulus (ms)")
    ax.set_ylabel("transducer force (g)")
    ax.set_xlim(0, t_ms[-1])
    ax.set_title(f"Plantaris twitch, {M_G:g} g on {KE_G_PER_MM:g} g/mm: max error "
                 f"{100 * tw.max_rel_error:.3f} % of the peak", fontsize=10)
    ax.legend(frameon=False, loc="upper right")
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    return {"max_rel_error": tw.max_rel_error, "peak_g": float(np.max(np.abs(sim_g)))}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "images" / "twitch.png")
    a = ap.parse_args(argv)
    nums = draw(a.out)
    print(f"readme_figure: wrote {a.out} (max error {100 * nums['max_rel_error']:.3f} % of "
          f"the {nums['peak_g']:.1f} g peak)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
