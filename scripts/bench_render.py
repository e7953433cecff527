"""Benchmark of rig render: ms per frame at 640x480, and a 0.5 s twitch video.

Usage: python scripts/bench_render.py [--out bench-results/render.json] [--backend osmesa]

Prints and writes (JSON) the milliseconds per frame (scene + trace + text,
no encoding) and the wall time of ``render_video`` for a 0.5 s twitch at x10
slow motion and 30 fps (150 frames), serial (1 process) and parallel (2
processes), with their ratio measured in the same run.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

from rig.output import render as R
from rig.workflows.experiments import run_twitch
from rig.model.params import Load, preset


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="bench-results/render.json")
    ap.add_argument("--backend", choices=R.BACKENDS, default=None)
    ap.add_argument("--frames", type=int, default=60, help="frames for the ms/frame figure")
    a = ap.parse_args()
    backend = a.backend or R.default_backend()
    rec = run_twitch(preset("plantaris"), Load(ke=647.24, M=0.3), duration_s=0.5).recording
    opts = R.RenderOptions(width=640, height=480, fps=30, magnify=10, slowmo=10, backend=backend)
    plan = R.plan_frames(rec, opts)
    with R.Renderer(plan) as r:
        r.frame(0)  # warm-up: shader compilation
        t0 = time.perf_counter()
        for k in range(a.frames):
            r.frame(k % plan.n_frames)
        ms_frame = 1e3 * (time.perf_counter() - t0) / a.frames
    walls = {}
    with tempfile.TemporaryDirectory() as d:
        for workers in (1, 2):
            t0 = time.perf_counter()
            R.render_video(rec, Path(d) / f"w{workers}.mp4", opts, workers=workers)
            walls[workers] = time.perf_counter() - t0
    res = {"backend": backend, "cpu_count": os.cpu_count(), "size_px": [640, 480],
           "ms_per_frame": round(ms_frame, 2), "twitch_duration_s": 0.5, "slowmo": 10, "fps": 30,
           "frames": plan.n_frames, "wall_s_serial": round(walls[1], 3),
           "wall_s_parallel_2": round(walls[2], 3),
           "parallel_speedup": round(walls[1] / walls[2], 3)}
    print(json.dumps(res, indent=1))
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    Path(a.out).write_text(json.dumps(res, indent=1) + "\n")


if __name__ == "__main__":
    main()
