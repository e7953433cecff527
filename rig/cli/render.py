"""``rig render``: a video of a twitch, a short stimulus train or a saved Recording.

The GL context is made by :mod:`rig.output.render` with the backend it is given
(``--backend``, else its default), so the backend does not depend on import
order. This command, not the library, sets ``MUJOCO_GL`` to that backend when
it is unset, so that the rendering processes it starts import mujoco with it.
The video is written into the output layer's staging folder and moved into
place only when complete.
"""

from __future__ import annotations

import os
from pathlib import Path

from rig.errors import ParameterError
from rig.model.builder import INTEGRATORS
from rig.cli import options as o
from rig.cli.output import emit, output_set, say
from rig.cli.run import progress_for

#: Simulated time of a twitch or train video, s (0.5 s at x10 slow motion, 30 fps = 150 frames).
RENDER_DURATION_S = 0.5
VIDEO_FORMATS = (".mp4", ".gif")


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
                   help="output video, .mp4 or .gif (appears only when complete)")
    o.add_muscle_load_options(p)
    g = p.add_argument_group("what to show")
    g.add_argument("--recording", metavar="FILE",
                   help="a saved Recording (.npz or .csv, e.g. from rig twitch --out); "
                        "it fixes the muscle, load, stimuli and step, so their options are "
                        "refused with it")
    g.add_argument("--train", choices=("regular", "poisson"),
                   help="a stimulus train instead of one twitch")
    g.add_argument("--rate", default="20", metavar="PER_S",
                   help="rate of the train, impulses/s (default 20)")
    g.add_argument("--seed", default="0", metavar="N", help="seed of a Poisson train (default 0)")
    g.add_argument("--duration", default=None, metavar="SECONDS",
                   help=f"simulated time shown, s (default {RENDER_DURATION_S:g}; a recording: "
                        "all of it)")
    o.add_dt_option(g)
    g.add_argument("--integrator", default="implicitfast", choices=tuple(INTEGRATORS))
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
    p.set_defaults(func=run, threads=None, recording_fixes=_recording_fixes(p))


#: What a recording fixes: its muscle and variants, load, stimuli, and how it was stepped.
RECORDING_FIXES = ("muscle", *o.MUSCLE, "ke", "M", "D", *o.VARIANTS, "rate", "seed", "dt",
                   "max_error", "integrator", "engine")


def _recording_fixes(p) -> dict:
    """``dest -> (flag, default)`` of the options a recording fixes, from the parser."""
    return {a.dest: (next(s for s in a.option_strings if s.startswith("--")), a.default)
            for a in p._actions if a.dest in RECORDING_FIXES and a.option_strings}


def check_recording_options(args) -> None:
    """Refuse, with ``--recording``, an option the recording fixes (exit 2 before any work).

    An option counts as given when its value differs from the parser's default.
    """
    for dest, (flag, default) in getattr(args, "recording_fixes", {}).items():
        value = getattr(args, dest, default)
        if value != default:
            raise ParameterError(
                f"{flag} = {value!r} does not apply with --recording: the recording fixes the "
                "muscle, load, stimuli and step it was made with, and is drawn as recorded; "
                f"allowed: leave {flag} out, or render a new run without --recording")


def _positive(args, option: str, high: float) -> float:
    return o.quantity_option(args, option, "time", high=high)


def options_from_args(args):
    """RenderOptions from the command line (validated)."""
    from rig.output.render import RenderOptions, check_options
    duration = None if args.duration is None else o.time_option(args, "--duration")
    opts = RenderOptions(width=o.int_option(args, "--width", low=32, high=1 << 16),
                         height=o.int_option(args, "--height", low=32, high=1 << 16),
                         fps=_positive(args, "--fps", 240.0),
                         magnify=_positive(args, "--magnify", 1e4),
                         slowmo=_positive(args, "--slowmo", 1e4), duration_s=duration,
                         backend=args.backend)
    check_options(opts)
    if Path(args.out).suffix.lower() not in VIDEO_FORMATS:
        raise ParameterError(f"--out = {args.out!r}: unknown format "
                             f"{Path(args.out).suffix or '(none)'!r}; allowed: "
                             f"{', '.join(VIDEO_FORMATS)}")
    return opts


def set_gl_env(backend: str) -> None:
    """Set ``MUJOCO_GL`` to ``backend`` ("osmesa" or "egl") unless the user set it.

    For the rendering processes this command starts (``--workers``): mujoco
    reads the variable once, at its first import, which in this process has
    already happened (:func:`rig.output.render.check_backend` has checked that
    it agrees with the backend).
    """
    if not os.environ.get("MUJOCO_GL", "").strip():
        os.environ["MUJOCO_GL"] = backend


def condition_from_args(args, duration_s: float):
    """The Condition to simulate (twitch or train), validated before any work."""
    from rig.engines import Condition, check_condition
    from rig.model.stimulus import poisson_train, regular_train, single_stimulus
    from rig.theory.predict import resolve_dt
    muscle, load = o.muscle_from_args(args), o.load_from_args(args)
    nl = o.nonlinearity_from_args(args)
    kw = o.sim_kwargs(args)
    kw["dt"] = resolve_dt(muscle, load, kw["dt"], kw["integrator"],
                          max_error=o.percent_option(args, "--max-error"),
                          duration_s=duration_s, nonlinearity=nl).dt_s
    engine = kw.pop("engine")
    rate = o.quantity_option(args, "--rate", "rate", high=o.RATE_MAX_HZ)
    seed = o.int_option(args, "--seed", low=0, high=2 ** 63 - 1)
    if args.train is None:
        train = single_stimulus(duration_s)
    else:
        train = (regular_train(rate, duration_s) if args.train == "regular"
                 else poisson_train(rate, duration_s, seed=seed))
    cond = Condition(muscle, load, train, name=args.train or "twitch", nonlinearity=nl, **kw)
    check_condition(cond, engine)
    return cond, engine


def run(args) -> int:
    import warnings

    from rig.io.recording import Recording
    from rig.output.render import check_backend, render_video
    from rig.engines import simulate_one
    opts = options_from_args(args)
    set_gl_env(check_backend(opts.backend))
    o.quantity_option(args, "--rate", "rate", high=o.RATE_MAX_HZ)
    o.int_option(args, "--seed", low=0, high=2 ** 63 - 1)
    workers = None if args.workers is None else o.int_option(args, "--workers", low=1, high=64)
    duration = RENDER_DURATION_S if opts.duration_s is None else opts.duration_s
    if args.recording:
        if args.train:
            raise ParameterError("--recording and --train exclude each other; give one")
        check_recording_options(args)
        try:
            rec, cond, engine = Recording.load(args.recording), None, None
        except ParameterError as exc:
            raise ParameterError(f"--recording: {exc}") from None
    else:
        o.time_option(args, "--duration") if args.duration is not None else None
        cond, engine = condition_from_args(args, duration)
    with output_set(args.out, kind="file", command="rig render") as out:
        if cond is not None:
            rec = simulate_one(cond, progress=progress_for(args, "simulate"), engine=engine)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                out.write_with(None, lambda p: render_video(rec, p, opts, workers=workers,
                                                            progress=progress_for(args, "render")))
            except ParameterError as exc:
                if args.recording:
                    raise ParameterError(f"--recording {args.recording!r}: {exc}") from None
                raise
        for w in caught:
            say(f"rig render: warning: {w.message}")
        out.ready()
        if not args.quiet:
            emit(f"wrote {out.final()} ({opts.width}x{opts.height} px, {opts.fps:g} fps)")
        out.commit()
    return 0
