"""PNG snapshot of ``tools.render.plots.case_figure`` (matplotlib Agg) for a fixed twin.yaml case.

The case (traces and computed rest of both vehicles) is stored in
tests/data/twin_case.json, so a change of the physics does not move the
picture: this file tests the drawing only.  The picture is rendered at a
fixed size and dpi and compared with tests/snapshots/twin_case.png by the RMS
of the pixel difference (``matplotlib.testing.compare.compare_images``, 0-255
scale).

Robust to fonts, sensitive to geometry: before saving, every text artist
(titles, axis labels, tick labels) and the legend are hidden, and the subplot
margins that ``tight_layout`` derived from the text sizes are reset to fixed
values.  What is left (outlines, paths, marks, grid, ticks) depends only on
the geometry and the data limits, so font rendering differences between
machines cannot fail the test, while a vehicle moved by a few centimetres of
the drawing does (see the perturbation tests below, which prove it).

Regenerate the reference after an intended change of the drawing with

    CRASHRECON_UPDATE_SNAPSHOTS=1 python -m pytest tests/test_plot_snapshot.py

then look at tests/snapshots/twin_case.png before committing it.  On a
failure, the rendered image and a ``-failed-diff.png`` are left in pytest's
tmp_path (printed in the message).
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import shutil
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from crashrecon.sim.scenario import Pose  # noqa: E402
from crashrecon.tools.render import plots as plot  # noqa: E402
from matplotlib.image import imread  # noqa: E402
from matplotlib.testing.compare import compare_images  # noqa: E402
from matplotlib.text import Text  # noqa: E402

HERE = Path(__file__).parent
CASE = HERE / "data" / "twin_case.json"
REFERENCE = HERE / "snapshots" / "twin_case.png"
UPDATE = os.environ.get("CRASHRECON_UPDATE_SNAPSHOTS") == "1"
DPI = 60  # [dots per inch]: case_figure is 6.4 x 6.0 in per panel -> 384 x 360 px
TOLERANCE = 1.0  # RMS of the pixel difference, 0-255 scale
MARGINS = {"left": 0.1, "right": 0.97, "bottom": 0.08, "top": 0.92}  # fixed, text-free layout


def load_case() -> tuple[dict, dict]:
    """(traces, rest) of tests/data/twin_case.json in the form draw_case takes."""
    data = json.loads(CASE.read_text(encoding="utf-8"))
    traces = {side: [tuple(p) for p in points] for side, points in data["traces"].items()}
    return traces, data["rest"]


def render(scenario, traces: dict, rest: dict, path: Path, *, title: str = "cost 1.23",
           rc: dict | None = None) -> Path:
    """Draw the case with every text hidden and a fixed layout; save it as PNG at ``path``.

    matplotlib's default style first (no user matplotlibrc leaks in), then ``rc``.
    """
    with plt.style.context("default"), matplotlib.rc_context(rc or {}):
        fig = plot.case_figure(scenario, [(traces, rest, title)], suptitle="twin: snapshot")
        try:
            for artist in fig.findobj(Text):
                artist.set_visible(False)
            for ax in fig.axes:
                legend = ax.get_legend()
                if legend is not None:
                    legend.set_visible(False)
            fig.subplots_adjust(**MARGINS)  # replaces the font-dependent tight_layout
            fig.savefig(path, dpi=DPI, metadata={"Software": None})
        finally:
            plot.close(fig)
    return path


def rms_against_reference(actual: Path) -> float:
    """RMS pixel difference from the stored reference (0.0 when identical)."""
    result = compare_images(str(REFERENCE), str(actual), tol=TOLERANCE, in_decorator=True)
    return 0.0 if result is None else float(result["rms"])


@pytest.fixture(scope="module")
def case():
    return load_case()


@pytest.fixture(scope="module")
def reference(twin, case, tmp_path_factory) -> Path:
    """The stored reference; rewritten first when CRASHRECON_UPDATE_SNAPSHOTS=1."""
    if UPDATE:
        REFERENCE.parent.mkdir(parents=True, exist_ok=True)
        fresh = render(twin, *case, tmp_path_factory.mktemp("snapshot") / "twin_case.png")
        shutil.copyfile(fresh, REFERENCE)
    if not REFERENCE.exists():
        pytest.fail(f"no reference picture {REFERENCE}; create it with "
                    "CRASHRECON_UPDATE_SNAPSHOTS=1 python -m pytest tests/test_plot_snapshot.py")
    return REFERENCE


def test_case_figure_matches_the_reference(twin, case, reference, tmp_path):
    actual = render(twin, *case, tmp_path / "twin_case.png")
    rms = rms_against_reference(actual)
    assert rms <= TOLERANCE, f"RMS {rms:.3f} > {TOLERANCE}; see {actual} and its -failed-diff.png"


def test_reference_shows_both_vehicles(reference):
    """Guard against a blank or one-sided reference being stored by an update."""
    image = imread(reference)[..., :3]  # RGB in [0, 1]
    assert image.shape[:2] == (360, 384)
    ink = np.any(image < 0.9, axis=-1)
    assert 0.02 < ink.mean() < 0.5
    for colour in plot.COLOURS.values():
        rgb = np.array(matplotlib.colors.to_rgb(colour))
        assert np.any(np.all(np.abs(image - rgb) < 0.03, axis=-1)), f"no pixel of {colour}"


def test_text_changes_do_not_fail_the_snapshot(twin, case, reference, tmp_path):
    """Titles and labels are hidden: a different title (other glyphs) still matches."""
    actual = render(twin, *case, tmp_path / "retitled.png", title="a much longer title, Wg")
    assert rms_against_reference(actual) <= TOLERANCE


def test_other_fonts_do_not_fail_the_snapshot(twin, case, reference, tmp_path):
    """Another family and size change every glyph metric (and tight_layout's margins,
    which the fixed layout replaces): the picture must still match."""
    rc = {"font.family": "monospace", "font.size": 15, "text.hinting": "none"}
    actual = render(twin, *case, tmp_path / "other_font.png", rc=rc)
    assert rms_against_reference(actual) <= TOLERANCE


def moved_rest(rest: dict, side: str, *, dx: float = 0.0, dyaw_deg: float = 0.0) -> dict:
    changed = {s: dict(values) for s, values in rest.items()}
    changed[side]["x"] += dx
    changed[side]["yaw_deg"] += dyaw_deg
    return changed


@pytest.mark.parametrize(
    "change",
    ["A rest moved 0.05 m", "A rest moved 0.3 m", "B rest turned 5 deg", "A path shifted 0.3 m",
     "B measured rest moved"],
)
def test_snapshot_fails_when_the_geometry_changes(twin, case, reference, tmp_path, change):
    """The comparison is sensitive: each small geometric change exceeds the tolerance."""
    traces, rest = case
    scenario = twin
    if change == "A rest moved 0.05 m":  # 5 cm: about one pixel at this size
        rest = moved_rest(rest, "A", dx=0.05)
    elif change == "A rest moved 0.3 m":
        rest = moved_rest(rest, "A", dx=0.3)
    elif change == "B rest turned 5 deg":
        rest = moved_rest(rest, "B", dyaw_deg=5.0)
    elif change == "A path shifted 0.3 m":
        traces = dict(traces, A=[(t, x, y + 0.3, yaw) for t, x, y, yaw in traces["A"]])
    else:
        pose = twin.measured_rest["B"]
        moved = Pose(pose.x - 0.3, pose.y, pose.yaw + math.radians(3.0))
        scenario = dataclasses.replace(twin, measured_rest={**twin.measured_rest, "B": moved})
    actual = render(scenario, traces, rest, tmp_path / "changed.png")
    rms = rms_against_reference(actual)
    assert rms > 3 * TOLERANCE, f"{change}: RMS only {rms:.3f}"
