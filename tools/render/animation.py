"""The crash as a movie (GIF through pillow, MP4 through imageio-ffmpeg's bundled ffmpeg).

A top view of both vehicles from just before the impact to rest: the outlines
moving, their paths growing, the impact point O, the measured rest outlines with
their tolerance rectangles, and a clock.  Off-screen (matplotlib's Agg backend).
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib import animation  # noqa: E402
from matplotlib.patches import Polygon  # noqa: E402

from sim.scenario import SIDES  # noqa: E402
from tools.output import UsageError, write_atomic  # noqa: E402
from tools.render.motion import APPROACH_NOTE, HOLD_TIME, Motion, extent  # noqa: E402
from tools.render.plots import COLOURS, outline_world  # noqa: E402

FIGURE_SIZE = (6.4, 5.6)  # [in]
FORMATS = ("gif", "mp4")


class CrashFigure:
    """A figure showing one frame of a motion at a time (``show(k)``)."""

    def __init__(self, motion: Motion, *, title: str | None = None) -> None:
        self.motion = motion
        scenario = motion.scenario
        self.fig, self.ax = plt.subplots(figsize=FIGURE_SIZE)
        ax = self.ax
        tol = scenario.admissible_position
        for side in SIDES:
            vehicle, measured = scenario.vehicles[side], scenario.measured_rest[side]
            ax.add_patch(Polygon(outline_world(vehicle, measured.x, measured.y, measured.yaw),
                                 closed=True, fill=False, color=COLOURS[side], lw=1.4, ls="--",
                                 label=f"{side} measured rest"))  # fmt: skip
            ax.add_patch(Polygon(outline_world(vehicle, measured.x, measured.y, measured.yaw,
                                               tol), closed=True, fill=False, color="0.4",
                                 lw=0.7, label="tolerance" if side == "A" else None))  # fmt: skip
        ax.plot([scenario.impact_point[0]], [scenario.impact_point[1]], marker="x", ms=9,
                color="black", ls="none", label="impact point O")  # fmt: skip
        self.bodies, self.paths = {}, {}
        for side in SIDES:
            self.paths[side], = ax.plot([], [], color=COLOURS[side], lw=1.3)
            self.bodies[side] = ax.add_patch(Polygon([(0, 0)] * 4, closed=True, alpha=0.55,
                                                     color=COLOURS[side], label=side))  # fmt: skip
        x0, x1, y0, y1 = extent(motion)
        ax.set_xlim(x0, x1)
        ax.set_ylim(y0, y1)
        ax.set_aspect("equal")
        ax.grid(True, lw=0.3, alpha=0.6)
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_title(title or f"{scenario.name}: {motion.label}", fontsize=10)
        ax.legend(loc="best", fontsize=7, framealpha=0.85)
        self.clock = ax.text(0.02, 0.97, "", transform=ax.transAxes, va="top", fontsize=11,
                             family="monospace")  # fmt: skip
        self.fig.text(0.01, 0.005, APPROACH_NOTE, fontsize=6,
                      color="0.35")  # fmt: skip
        self.fig.tight_layout()

    def show(self, k: int) -> list:
        """Draw frame ``k``; returns the artists that changed."""
        motion = self.motion
        t = motion.times[k]
        for side in SIDES:
            x, y, yaw = motion.poses[side][k]
            self.bodies[side].set_xy(outline_world(motion.scenario.vehicles[side], x, y, yaw))
            self.paths[side].set_data(motion.poses[side][: k + 1, 0],
                                      motion.poses[side][: k + 1, 1])  # fmt: skip
        phase = "approach (extrapolated)" if t < 0 else (
            "run-out" if t < max(motion.stop_time.values()) else "at rest")
        self.clock.set_text(f"t = {t:+6.2f} s  {phase}")
        return [*self.bodies.values(), *self.paths.values(), self.clock]

    def close(self) -> None:
        plt.close(self.fig)


def frame_order(motion: Motion, fps: float) -> list[int]:
    """Every frame once, then the last one held for HOLD_TIME, so a loop pauses at rest."""
    hold = max(1, int(math.ceil(HOLD_TIME * fps)))
    return list(range(motion.frames)) + [motion.frames - 1] * hold


def ffmpeg_path() -> str:
    """imageio-ffmpeg's bundled ffmpeg, or a ``UsageError`` telling how to get it."""
    try:
        import imageio_ffmpeg
    except ImportError:
        raise UsageError("MP4 needs the 'video' extra (imageio-ffmpeg and its bundled ffmpeg): "
                         "pip install 'crashrecon[video]', or write a .gif") from None
    return imageio_ffmpeg.get_ffmpeg_exe()


def write_movie(motion: Motion, out: Path, *, fps: float, dpi: float = 80.0) -> None:
    """Write the motion to ``out`` (.gif or .mp4), atomically."""
    suffix = out.suffix.lower().lstrip(".")
    if suffix not in FORMATS:
        raise UsageError(f"--out {out}: the movie must end in .gif or .mp4")
    if suffix == "mp4":
        matplotlib.rcParams["animation.ffmpeg_path"] = ffmpeg_path()
        writer: animation.AbstractMovieWriter = animation.FFMpegWriter(
            fps=fps, codec="libx264", extra_args=["-pix_fmt", "yuv420p"])
    else:
        writer = animation.PillowWriter(fps=fps)
    figure = CrashFigure(motion)
    # the writer needs a real file name; write beside the target, then rename atomically
    temporary = out.with_name(f".{out.stem}.partial.{suffix}")
    out.parent.mkdir(parents=True, exist_ok=True)
    try:
        with writer.saving(figure.fig, str(temporary), dpi):
            for k in frame_order(motion, fps):
                figure.show(k)
                writer.grab_frame()
        write_atomic(out, temporary.read_bytes())
    finally:
        figure.close()
        temporary.unlink(missing_ok=True)
