"""The crash as a movie (GIF through pillow, MP4 through imageio-ffmpeg's bundled ffmpeg).

The frames are drawn by blitting (below) and handed to pillow or ffmpeg directly:
matplotlib's PillowWriter and FFMpegWriter redraw the whole figure, every tick
label included, for each frame, which made a 3 s crash take 17 s.

A top view of both vehicles from just before the impact to rest: the outlines
moving, their paths growing, the impact point O, the measured rest outlines with
their tolerance rectangles, and a clock.  Off-screen (matplotlib's Agg backend).
"""

from __future__ import annotations

import io
import math
import os
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from crashrecon.sim.scenario import SIDES  # noqa: E402
from crashrecon.tools.output import UsageError, write_atomic  # noqa: E402
from crashrecon.tools.render.motion import APPROACH_NOTE, HOLD_TIME, Motion, extent  # noqa: E402
from crashrecon.tools.render.plots import COLOURS, outline_world  # noqa: E402
from matplotlib.patches import Polygon  # noqa: E402

FIGURE_SIZE = (6.4, 5.6)  # [in]


class CrashFigure:
    """A figure showing one frame of a motion at a time: ``frame(k)`` gives its pixels.

    The still parts (grid, labels, measured rest, O) are drawn once; each frame
    restores them and draws only the moving vehicles, their paths and the clock
    (matplotlib's blitting), which is several times faster than a full redraw.
    """

    def __init__(self, motion: Motion, *, dpi: float = 80.0, title: str | None = None) -> None:
        self.motion = motion
        scenario = motion.scenario
        self.fig, self.ax = plt.subplots(figsize=FIGURE_SIZE, dpi=dpi)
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
        self.bodies: dict[str, Polygon] = {}
        self.paths = {}
        for side in SIDES:
            self.paths[side], = ax.plot([], [], color=COLOURS[side], lw=1.3, animated=True)
            self.bodies[side] = Polygon([(0, 0)] * 4, closed=True, alpha=0.55,
                                        color=COLOURS[side], label=side, animated=True)
            ax.add_patch(self.bodies[side])
        x0, x1, y0, y1 = extent(motion)
        ax.set_xlim(x0, x1)
        ax.set_ylim(y0, y1)
        ax.set_aspect("equal")
        ax.grid(True, lw=0.3, alpha=0.6)
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_title(title or f"{scenario.name}: {motion.label}", fontsize=10)
        ax.legend(loc="upper right", fontsize=7, framealpha=0.85)
        self.clock = ax.text(0.02, 0.97, "", transform=ax.transAxes, va="top", fontsize=10,
                             family="monospace", animated=True)  # fmt: skip
        self.fig.text(0.01, 0.005, APPROACH_NOTE, fontsize=6, color="0.35")
        self.fig.tight_layout()
        self._background = None

    @property
    def moving(self) -> list:
        return [*self.paths.values(), *self.bodies.values(), self.clock]

    def show(self, k: int) -> None:
        """Move the vehicles, paths and clock to frame ``k`` (no drawing)."""
        motion = self.motion
        t = motion.times[k]
        for side in SIDES:
            x, y, yaw = motion.poses[side][k]
            self.bodies[side].set_xy(outline_world(motion.scenario.vehicles[side], x, y, yaw))
            self.paths[side].set_data(motion.poses[side][: k + 1, 0],
                                      motion.poses[side][: k + 1, 1])  # fmt: skip
        phase = "approach (extrapolated)" if t < 0 else (
            "run-out" if t < max(motion.stop_time.values()) else "at rest")
        self.clock.set_text(f"t = {t:+5.2f} s  {phase}")

    def frame(self, k: int) -> np.ndarray:
        """The pixels (height, width, RGB) of frame ``k``."""
        canvas: Any = self.fig.canvas  # Agg: copy_from_bbox, restore_region, buffer_rgba
        if self._background is None:  # the still parts, once (after any change of layout)
            canvas.draw()
            self._background = canvas.copy_from_bbox(self.fig.bbox)
        canvas.restore_region(self._background)
        self.show(k)
        for artist in self.moving:
            self.ax.draw_artist(artist)
        return np.asarray(canvas.buffer_rgba())[..., :3].copy()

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
    return str(imageio_ffmpeg.get_ffmpeg_exe())


def gif_bytes(frames: list[np.ndarray], fps: float) -> bytes:
    """An endlessly looping GIF through pillow (what matplotlib's PillowWriter does)."""
    from PIL import Image

    # one palette for every frame, from the last (it holds every colour: paths complete);
    # mapping to a given palette is far cheaper than a median cut per frame
    palette = Image.fromarray(frames[-1]).quantize(colors=96, method=Image.Quantize.MEDIANCUT)
    mapped: dict[int, Image.Image] = {}  # held frames are the same array: map them once
    for f in frames:
        if id(f) not in mapped:
            mapped[id(f)] = Image.fromarray(f).quantize(palette=palette, dither=Image.Dither.NONE)
    images = [mapped[id(f)] for f in frames]
    buffer = io.BytesIO()
    images[0].save(buffer, format="GIF", save_all=True, append_images=images[1:],
                   duration=round(1000 / fps), loop=0)  # fmt: skip
    return buffer.getvalue()


def mp4_bytes(frames: list[np.ndarray], fps: float, folder: Path) -> bytes:
    """H.264 MP4 through imageio-ffmpeg's bundled ffmpeg (its encoder needs a real file)."""
    import imageio_ffmpeg

    height, width = frames[0].shape[:2]
    temporary = folder / f".crashrecon-{os.getpid()}.mp4"
    try:
        writer = imageio_ffmpeg.write_frames(str(temporary), (width, height), fps=fps,
                                             codec="libx264", pix_fmt_out="yuv420p",
                                             macro_block_size=2)  # fmt: skip
        writer.send(None)  # start the encoder
        for f in frames:
            writer.send(np.ascontiguousarray(f))
        writer.close()
        return temporary.read_bytes()
    finally:
        temporary.unlink(missing_ok=True)


def write_movie(motion: Motion, out: Path, *, fps: float, dpi: float = 80.0) -> int:
    """Write the motion to ``out`` (.gif or .mp4) atomically; returns the frame count."""
    suffix = out.suffix.lower()
    if suffix not in (".gif", ".mp4"):
        raise UsageError(f"--out {out}: the movie must end in .gif or .mp4")
    if suffix == ".mp4":
        ffmpeg_path()  # the clear message before any work
    figure = CrashFigure(motion, dpi=dpi)
    try:
        still = {k: figure.frame(k) for k in range(motion.frames)}
    finally:
        figure.close()
    frames = [still[k] for k in frame_order(motion, fps)]
    out.parent.mkdir(parents=True, exist_ok=True)
    data = gif_bytes(frames, fps) if suffix == ".gif" else mp4_bytes(frames, fps, out.parent)
    write_atomic(out, data)
    return len(frames)
