"""The crash playing inside the report: one inline SVG, its poses as JSON, a small script.

The SVG is drawn at the last frame (paths complete, vehicles at rest), so a
printed page or a browser without scripts still shows the whole crash; the
script (player.js) then plays it from the start, with play/pause and a time
slider.  Coordinates are metres, y up (the SVG's y is flipped once).
"""

from __future__ import annotations

import json
import math
from html import escape
from importlib import resources

from crashrecon.sim.scenario import SIDES
from crashrecon.tools.render.motion import APPROACH_NOTE, Motion, extent
from crashrecon.tools.render.plots import COLOURS, outline_world

WIDTH_PX = 640  # [px] of the drawing on screen


def _points(corners) -> str:
    return " ".join(f"{x:.3f},{y:.3f}" for x, y in corners)


def _grid(x0: float, x1: float, y0: float, y1: float) -> tuple[list[str], list[str]]:
    """Grid lines every metre and labels at a round step (1, 2 or 5 m), text unflipped."""
    span = max(x1 - x0, y1 - y0)
    step = next(s for s in (1, 2, 5, 10, 20, 50) if span / s <= 10)
    lines, labels = [], []
    for k in range(math.ceil(x0), math.floor(x1) + 1):
        lines.append(f'<line x1="{k}" y1="{y0:.3f}" x2="{k}" y2="{y1:.3f}"/>')
        if k % step == 0:
            labels.append(f'<text x="{k}" y="{-y0 - 0.15:.3f}" text-anchor="middle">{k}</text>')
    for k in range(math.ceil(y0), math.floor(y1) + 1):
        lines.append(f'<line x1="{x0:.3f}" y1="{k}" x2="{x1:.3f}" y2="{k}"/>')
        if k % step == 0 and y0 + 0.6 < k < y1 - 0.4:  # clear of the x labels and the top
            labels.append(f'<text x="{x0 + 0.15:.3f}" y="{-k - 0.08:.3f}">{k}</text>')
    return [f'<g class="grid">{"".join(lines)}</g>'], labels


def motion_data(motion: Motion) -> dict:
    """What player.js needs: frame times, poses and each body outline relative to R."""
    return {
        "t": [round(float(t), 4) for t in motion.times],
        "stop": max(motion.stop_time.values()),
        "sides": {
            side: {
                "x": [round(float(v), 3) for v in motion.poses[side][:, 0]],
                "y": [round(float(v), 3) for v in motion.poses[side][:, 1]],
                "yaw": [round(float(v), 4) for v in motion.poses[side][:, 2]],
                "outline": [list(c) for c in motion.scenario.vehicles[side].outline()],
            }
            for side in SIDES
        },
    }


def _script_json(data: dict) -> str:
    """JSON safe inside a <script> element (no "</" can close it early)."""
    return json.dumps(data, separators=(",", ":")).replace("</", "<\\/")


def player_html(motion: Motion) -> str:
    """The figure: SVG, controls, caption and the poses (no script: see ``PLAYER_SCRIPT``)."""
    scenario = motion.scenario
    x0, x1, y0, y1 = extent(motion)
    height = WIDTH_PX * (y1 - y0) / (x1 - x0)
    grid, labels = _grid(x0, x1, y0, y1)
    tol = scenario.admissible_position
    ground = [*grid]
    for side in SIDES:
        vehicle, colour = scenario.vehicles[side], COLOURS[side]
        at, rest = scenario.at_impact[side], scenario.measured_rest[side]
        ground.append(f'<polygon class="tolerance" points="'
                      f'{_points(outline_world(vehicle, rest.x, rest.y, rest.yaw, tol))}"/>')
        ground.append(f'<polygon class="measured" stroke="{colour}" points="'
                      f'{_points(outline_world(vehicle, rest.x, rest.y, rest.yaw))}"/>')
        ground.append(f'<polygon class="at-impact" stroke="{colour}" points="'
                      f'{_points(outline_world(vehicle, at.x, at.y, at.yaw))}"/>')
    ox, oy = scenario.impact_point
    ground.append(f'<path class="impact-point" d="M{ox - 0.25:.3f},{oy - 0.25:.3f}l0.5,0.5'
                  f'm-0.5,0l0.5,-0.5"/>')
    moving = []
    for side in SIDES:
        pose = motion.poses[side]
        corners = outline_world(scenario.vehicles[side], *pose[-1])
        moving.append(f'<polyline id="path-{side}" class="path" stroke="{COLOURS[side]}" '
                      f'points="{_points(pose[:, :2])}"/>')
        moving.append(f'<polygon id="body-{side}" class="body" fill="{COLOURS[side]}" '
                      f'points="{_points(corners)}"/>')
        moving.append(f'<line id="front-{side}" class="front" x1="{corners[0][0]:.3f}" '
                      f'y1="{corners[0][1]:.3f}" x2="{corners[3][0]:.3f}" '
                      f'y2="{corners[3][1]:.3f}"/>')
    legend = " ".join(
        f'<span class="key" style="color:{COLOURS[s]}">&#9632; {s}</span>' for s in SIDES)
    t_end = motion.times[-1]
    return f"""<figure class="player" id="player">
<svg viewBox="{x0:.3f} {-y1:.3f} {x1 - x0:.3f} {y1 - y0:.3f}" width="{WIDTH_PX}"
 height="{height:.0f}" role="img" aria-label="top view of the crash, animated">
<g transform="scale(1,-1)">{"".join(ground)}{"".join(moving)}</g>
<g class="labels">{"".join(labels)}</g>
</svg>
<div class="controls">
<button type="button" id="play" aria-label="play or pause">Pause</button>
<input type="range" id="time" min="0" max="{motion.frames - 1}" value="{motion.frames - 1}"
 step="1" aria-label="time">
<output id="clock">t = {t_end:+.2f} s</output>
<label>speed <select id="rate"><option value="0.25">&#188;&#215;</option>
<option value="0.5">&#189;&#215;</option><option value="1" selected>1&#215;</option>
</select></label>
</div>
<figcaption>{legend}: {escape(scenario.name)}, {escape(motion.label)}
(cost {motion.cost:.3g}), re-simulated with the pymunk engine; t = 0 is the impact, the
cross is the impact point O, dashed outlines the measured rest poses inside their
tolerance rectangles (&#177;{tol:g} m), faint outlines the poses at impact.
{escape(APPROACH_NOTE)}.</figcaption>
<script type="application/json" id="motion-data">{_script_json(motion_data(motion))}</script>
</figure>"""


PLAYER_SCRIPT = resources.files("crashrecon.tools.render").joinpath("player.js").read_text("utf-8")
