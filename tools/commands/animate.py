"""crashrecon animate: the crash as a GIF or MP4, re-simulated from a record alone."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from crashrecon.tools.output import UsageError
from crashrecon.tools.render.inputs import load_records
from crashrecon.tools.render.motion import (
    LEAD_TIME,
    MOTION_PREFERENCE,
    conditions,
    scenario_of,
    simulate_motion,
)

NAME = "animate"
HELP = ("A top view of the crash from just before the impact to rest, as GIF (or MP4 with the "
        "'video' extra), re-simulated with pymunk from a record of identify, replay, posterior "
        "or sensitivity.")
MAX_FPS = 60  # [1/s]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("path", help="output folder or JSON record (result.json, replay.json, "
                        "posterior.json, sensitivity.json)")
    parser.add_argument("--out", default=None, metavar="FILE.gif|FILE.mp4",
                        help="the movie (default crash.gif beside the record)")
    parser.add_argument("--fps", type=float, default=20.0,
                        help="frames per second (default 20)")
    parser.add_argument("--speed", type=float, default=1.0,
                        help="crash seconds per movie second (default 1: real time; 0.25: "
                        "four times slower)")


def check_options(args: argparse.Namespace) -> None:
    if not 0 < args.fps <= MAX_FPS:
        raise UsageError(f"--fps {args.fps:g}: must be above 0 and at most {MAX_FPS}")
    if not 0 < args.speed <= 100:
        raise UsageError(f"--speed {args.speed:g}: must be above 0 and at most 100")


def run(args: argparse.Namespace) -> int:
    check_options(args)
    started = time.perf_counter()
    records = load_records([args.path])
    record = min(records, key=lambda r: MOTION_PREFERENCE.index(r.kind))
    out = Path(args.out) if args.out else record.path.parent / "crash.gif"
    if out.suffix.lower() not in (".gif", ".mp4"):
        raise UsageError(f"--out {out}: the movie must end in .gif or .mp4")
    from crashrecon.tools.render.animation import ffmpeg_path, write_movie

    if out.suffix.lower() == ".mp4":
        ffmpeg_path()  # fail before simulating when the extra is missing
    parameters, label = conditions(record.kind, record.data, str(record.path))
    scenario = scenario_of(record.data, str(record.path))
    motion = simulate_motion(scenario, parameters, fps=args.fps, speed=args.speed, label=label)
    frames = write_movie(motion, out, fps=args.fps)
    print(f"{scenario.name}: {label} (cost {motion.cost:.3g}), t = -{LEAD_TIME:g} s to "
          f"{motion.times[-1]:.2f} s in {frames} frames; wrote {out} in "
          f"{time.perf_counter() - started:.1f} s")
    return 0
