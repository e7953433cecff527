"""``rig render``: a video of a twitch, a short stimulus train or a saved Recording.

Registered by :func:`rig.cli._extensions`. Importing :mod:`rig.render` sets
``MUJOCO_GL`` (osmesa, or egl with a GPU) when unset; the GL context itself is
made by rig.render, so the backend does not depend on import order.
"""

from __future__ import annotations

import math

from .cli import (add_muscle_load_options, float_option, int_option, load_from_args,
                  muscle_from_args, progress_for, sim_kwargs)
from .errors import ParameterError
from .model import DEFAULT_DT, INTEGRATORS

#: Simulated time of a twitch or train video, s (0.5 s at x10 slow motion, 30 fps = 150 frames).
RENDER_DURATION_S = 0.5


def register(sub) -> None:
    """Add the ``render`` sub-command to the ``rig`` parser."""
    p = sub.add_parser(
        "render", help="render a video (mp4/gif) of the rig moving, with the force trace",
        description="Render the rig as a lab drawing, moving with a twitch (default), a short "
                    "stimulus train (--train) or a saved recording (--recording), above a live "
                    "trace of the transducer force. Magnification and slow motion change the "
                    "picture only. Headless: OSMesa on CPU (apt-get install -y libosmesa6), "
                    "EGL on a GPU.")
    p.add_argument("--out", required=True, metavar="FILE",
                   help="output video, .mp4 or .gif (written atomically)")
    add_muscle_load_options(p)
    g = p.add_argument_group("what to show")
    g.add_argument("--recording", metavar="FILE",
                   help="a saved Recording (.npz or .csv, e.g. from rig twitch --out); "
                        "muscle and load options are then ignored")
    g.add_argument("--train", choices=("regular", "poisson"),
                   help="a stimulus train instead of one twitch")
    g.add_argument("--rate", default="20", metavar="PER_S",
                   help="rate of the train, impulses/s (default 20)")
    g.add_argument("--seed", default="0", metavar="N", help="seed of a Poisson train (default 0)")
    g.add_argument("--duration", default=None, metavar="SECONDS",
                   help=f"simulated time shown, s (default {RENDER_DURATION_S:g}; a recording: "
                        "all of it)")
    g.add_argument("--dt", default=str(DEFAULT_DT), metavar="SECONDS",
                   help=f"timestep, s (default {DEFAULT_DT:g})")
    g.add_argument("--integrator", default="implicitfast", choices=list(INTEGRATORS))
    v = p.add_argument_group("video (picture only; the simulation is unchanged)")
    v.add_argument("--width", default="640", metavar="PX", help="frame width, px (default 640)")
    v.add_argument("--height", default="480", metavar="PX", help="frame height, px (default 480)")
    v.add_argument("--fps", default="30", metavar="N", help="frames per second (default 30)")
    v.add_argument("--magnify", default="10", metavar="X",
                   help="motion magnification of the drawing (default 10; displacements are ~1 mm)")
    v.add_argument("--slowmo", default="10", metavar="X",
                   help="slow-motion factor: 1 s simulated lasts X s of video (default 10)")
    v.add_argument("--backend", choices=("osmesa", "egl"), default=None,
                   help="OpenGL backend (default: $MUJOCO_GL, else egl with an NVIDIA GPU, "
                        "else osmesa)")
    v.add_argument("--workers", default=None, metavar="N",
                   help="rendering processes (default 1; see scripts/bench_render.py)")
    v.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_render, threads=None)  # threads: read by rig.cli.sim_kwargs


def _positive(args, name: str) -> float:
    text = getattr(args, name)
    try:
        v = float(text)
    except (TypeError, ValueError):
        raise ParameterError(f"--{name} = {text!r} is not a number; allowed: > 0") from None
    if not (math.isfinite(v) and v > 0):
        raise ParameterError(f"--{name} = {text} is out of range; allowed: > 0")
    return v


def options_from_args(args):
    """RenderOptions from the command line (validated, with the output path)."""
    from .render import RenderOptions, check_options
    duration = None if args.duration is None else float_option(args, "duration")
    if duration is not None and not duration > 0:
        raise ParameterError(f"--duration = {args.duration} s is out of range; allowed: > 0 s")
    opts = RenderOptions(width=int_option(args, "width", low=1),
                         height=int_option(args, "height", low=1),
                         fps=_positive(args, "fps"), magnify=_positive(args, "magnify"),
                         slowmo=_positive(args, "slowmo"), duration_s=duration,
                         backend=args.backend)
    check_options(opts, args.out)
    return opts


def recording_from_args(args, duration_s: float):
    """The Recording to show: loaded, or simulated (twitch or train)."""
    from .recording import Recording
    if args.recording:
        if args.train:
            raise ParameterError("--recording and --train exclude each other; give one")
        try:
            return Recording.load(args.recording)
        except ParameterError as exc:
            raise ParameterError(f"--recording: {exc}") from None
    from .simulate import Condition, simulate_one
    from .stimulus import poisson_train, regular_train, single_stimulus
    muscle, load = muscle_from_args(args), load_from_args(args)
    kw = sim_kwargs(args)
    if args.train is None:
        train = single_stimulus(duration_s)
    else:
        rate = float_option(args, "rate", "rate")
        try:
            train = (regular_train(rate, duration_s) if args.train == "regular"
                     else poisson_train(rate, duration_s, seed=int_option(args, "seed")))
        except ParameterError as exc:
            raise ParameterError(f"--rate: {exc}") from None
    return simulate_one(Condition(muscle, load, train, name=args.train or "twitch", **kw),
                        progress=progress_for(args, "simulate"))


def cmd_render(args) -> int:
    from .render import render_video
    opts = options_from_args(args)
    workers = None if args.workers is None else int_option(args, "workers", low=1)
    duration = RENDER_DURATION_S if opts.duration_s is None else opts.duration_s
    rec = recording_from_args(args, duration)
    import sys
    import warnings
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        out = render_video(rec, args.out, opts, workers=workers,
                           progress=progress_for(args, "render"))
    for w in caught:
        print(f"rig render: warning: {w.message}", file=sys.stderr)
    if not args.quiet:
        print(f"wrote {out} ({opts.width}x{opts.height} px, {opts.fps:g} fps)")
    return 0
