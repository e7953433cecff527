"""What ``rig protocol NAME`` writes besides its JSON: the standard figure and the text line.

The figure is the result's own ``.plot()`` (:mod:`rig.protocols.drawing`),
saved as PNG atomically; the line restates numbers the result's
``to_dict()`` already holds (lengths in mm, forces in mN, work in J, power
in W): nothing here computes a number of its own.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["plot_protocol", "protocol_line"]


def plot_protocol(result, path: str | Path) -> Path:
    """Write the protocol's standard figure (``result.plot()``) to ``path`` as PNG."""
    from rig.output.plots import save_figure
    axes = np.ravel(np.atleast_1d(np.asarray(result.plot(), dtype=object)))
    fig = axes[0].figure
    try:
        return save_figure(fig, path)
    finally:
        import matplotlib.pyplot as plt
        plt.close(fig)


def _workloop(d: dict) -> str:
    cycles = d["cycles"]
    last = cycles[-1]
    stim = ("passive (no stimulation)" if not d["pulses"] else
            f"{d['pulses']} pulses at {d['stim_rate_hz']:g} Hz from {d['phase_pct']:.4g} % "
            "of each cycle")
    head = (f"workloop, {d['cycle_frequency_hz']:g} Hz, amplitude {d['amplitude_mm']:g} mm, "
            f"{len(cycles)} cycles, {stim}: cycle {last['cycle']} work {last['work_J']:.6g} J, "
            f"net power {last['net_power_W']:.6g} W; peak force {d['peak_force_mN']:.6g} mN")
    ref = d.get("reference")
    if ref is None:
        return head + "; no closed form (variants on)"
    return head + (f"; vs the linear closed form: largest difference "
                   f"{100 * ref['max_rel_difference']:.3g} % of the largest |work|")


def _s(value) -> str:
    return "none" if value is None else f"{value:.6g} s"


def _tetanus(d: dict) -> str:
    tm = d["isometric_timing"]
    plateau = d["plateau_force_mN"]
    plateau = "none (one pulse)" if plateau is None else f"{plateau:.6g} mN"
    rise = ", ".join(f"{p['percent']:g} % at {_s(p['time_s'])}" for p in tm["rising"])
    return (f"tetanus, {d['rate_hz']:g} Hz for {d['train_duration_s']:g} s ({d['pulses']} "
            f"pulses): peak {tm['force_peak_mN']:.6g} mN at {tm['time_peak_s']:.6g} s; "
            f"plateau {plateau}; rising {rise or '-'}")


def _force_frequency(d: dict) -> str:
    rows = d["rows"]
    sig = d["sigmoid"]
    fit = (f"no sigmoid: {d['sigmoid_reason']}" if sig is None
           else f"sigmoid f50 {sig['f50_hz']['value']:.4g} Hz")
    return (f"force-frequency, {len(rows)} rates {rows[0]['rate_hz']:g}-{rows[-1]['rate_hz']:g} "
            f"Hz for {d['train_duration_s']:g} s: plateau {rows[0]['plateau_force_mN']:.6g}-"
            f"{rows[-1]['plateau_force_mN']:.6g} mN; {fit}")


def _reference(d: dict) -> str:
    ref = d.get("reference")
    return ("" if ref is None else f"; vs the linear closed form: largest difference "
            f"{100 * ref['max_rel_difference']:.3g} %")


def _isovelocity(d: dict) -> str:
    rows, fit = d["rows"], d["fitted_line"]
    return (f"isovelocity, {len(rows)} ramps {rows[0]['velocity_mm_per_s']:g} to "
            f"{rows[-1]['velocity_mm_per_s']:g} mm/s through L0 at {d['crossing_time_s']:g} s "
            f"of a {d['rate_hz']:g} Hz tetanus: force at L0 {rows[0]['force_mN']:.6g} to "
            f"{rows[-1]['force_mN']:.6g} mN, fitted slope {fit['slope_mN_per_mm_per_s']:.6g} "
            f"mN/(mm/s)" + _reference(d))


def _isotonic(d: dict) -> str:
    rows = d["rows"]
    hill = "Hill fit" if d["hill"] is not None else f"no Hill fit: {d['hill_reason']}"
    return (f"isotonic, {len(rows)} clamps {rows[0]['force_mN']:.6g} to "
            f"{rows[-1]['force_mN']:.6g} mN released at {d['release_time_s']:g} s from "
            f"{d['force_at_release_mN']:.6g} mN: velocity {rows[0]['velocity_mm_per_s']:.6g} to "
            f"{rows[-1]['velocity_mm_per_s']:.6g} mm/s; {hill}")


def _impedance(d: dict) -> str:
    rows = d["rows"]
    return (f"impedance, rms {d['rms_mm']:g} mm over {d['band_hz'][0]:g}-{d['band_hz'][1]:g} "
            f"Hz, stimulus {d['stimulus']}: {len(rows)} frequencies, gain "
            f"{rows[0]['gain_mN_per_mm']:.6g} to {rows[-1]['gain_mN_per_mm']:.6g} mN/mm "
            f"(closed form {rows[0]['closed_gain_mN_per_mm']:.6g} to "
            f"{rows[-1]['closed_gain_mN_per_mm']:.6g})")


def _replay(d: dict) -> str:
    lab, model = d["lab"], d["model"]
    match = "on" if d["stimulus_matches_file"] else "NOT on"
    return (f"replay of {d['source']}: {d['samples']} samples at {d['sample_frequency_hz']:g} Hz, "
            f"{d['pulses']} pulses ({match} the file's Stim edges), {len(d['sines'])} sines; "
            f"peak force lab {lab['peak_force_mN']:.6g} mN (resting {lab['resting_force_mN']:.6g}"
            f" mN), model {model['peak_force_mN']:.6g} mN")


_LINES = {"replay": _replay, "workloop": _workloop, "tetanus": _tetanus,
          "force-frequency": _force_frequency, "isovelocity": _isovelocity,
          "isotonic": _isotonic, "impedance": _impedance}


def protocol_line(d: dict) -> str:
    """The one-line summary of a protocol's JSON document (``d["protocol"]`` names it)."""
    line = _LINES.get(d.get("protocol"))
    return d.get("protocol", "protocol") if line is None else line(d)
