"""crashrecon animate: the motion (closed-form approach, held rest), the movie files, the
first and last frames against stored snapshots, and the error messages.

The snapshot frames are drawn from tests/data/twin_case.json (stored traces), so a
change of the physics does not move them: they test the drawing only.  As in
tests/test_plot_snapshot.py every text is hidden and the margins fixed, so fonts
cannot fail them.  Regenerate after an intended change of the drawing with

    CRASHRECON_UPDATE_SNAPSHOTS=1 python -m pytest tests/test_animate.py

and look at tests/snapshots/animation_*.png before committing them.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from crashrecon.tools.cli import main  # noqa: E402
from crashrecon.tools.render.animation import CrashFigure, frame_order  # noqa: E402
from crashrecon.tools.render.motion import LEAD_TIME, frame_times, motion_from_traces  # noqa: E402
from crashrecon.tools.render.plots import COLOURS  # noqa: E402
from matplotlib.testing.compare import compare_images  # noqa: E402
from matplotlib.text import Text  # noqa: E402
from PIL import Image  # noqa: E402

HERE = Path(__file__).parent
CASE = HERE / "data" / "twin_case.json"
SNAPSHOTS = {"first": HERE / "snapshots" / "animation_first.png",
             "last": HERE / "snapshots" / "animation_last.png"}
UPDATE = os.environ.get("CRASHRECON_UPDATE_SNAPSHOTS") == "1"
DPI = 50  # [dots per inch]: 6.4 x 5.6 in -> 320 x 280 px
TOLERANCE = 1.0  # RMS of the pixel difference, 0-255 scale
MARGINS = {"left": 0.08, "right": 0.98, "bottom": 0.07, "top": 0.95}


@pytest.fixture(scope="module")
def twin_motion(twin):
    """The stored twin case at 10 frames per second of crash time."""
    data = json.loads(CASE.read_text(encoding="utf-8"))
    traces = {side: [tuple(p) for p in points] for side, points in data["traces"].items()}
    return motion_from_traces(twin, data["parameters"], traces, fps=10.0, speed=1.0,
                              label="snapshot")


def test_frame_times_run_from_before_the_impact_to_the_last_stop():
    times = frame_times(1.23, fps=20.0, speed=1.0)
    assert times[0] == pytest.approx(-LEAD_TIME)
    assert times[-1] == pytest.approx(1.23)
    assert np.diff(times)[:-1] == pytest.approx(0.05)
    slow = frame_times(1.23, fps=20.0, speed=0.25)  # four times slower: four times the frames
    assert slow.size == pytest.approx(4 * (times.size - 1), abs=4)


def test_approach_is_the_pre_impact_velocity_extrapolated_backwards(twin, twin_motion):
    """Closed form: with R at the CG, R(t) = R(0) + V (cos dir, sin dir) t for t < 0, and
    the yaw turns at omega.  The stored case's pre-impact conditions decide V, dir, omega."""
    p = twin_motion.parameters
    for side in ("A", "B"):
        at = twin.at_impact[side]
        k = 0  # t = -LEAD_TIME
        x, y, yaw = twin_motion.poses[side][k]
        t = twin_motion.times[k]
        direction = math.radians(p[f"dir_{side}_deg"])
        assert x == pytest.approx(at.x + p[f"V_{side}"] * math.cos(direction) * t, abs=1e-9)
        assert y == pytest.approx(at.y + p[f"V_{side}"] * math.sin(direction) * t, abs=1e-9)
        assert yaw == pytest.approx(at.yaw + p[f"omega_{side}"] * t, abs=1e-12)
        zero = int(np.argmin(np.abs(twin_motion.times)))
        assert twin_motion.times[zero] == pytest.approx(0.0, abs=1e-9)
        # at t = 0 the stored trace (rounded to 1e-6) takes over from the extrapolation
        assert twin_motion.poses[side][zero] == pytest.approx([at.x, at.y, at.yaw], abs=1e-6)


def test_vehicles_stay_at_rest_after_their_run_out(twin_motion):
    data = json.loads(CASE.read_text(encoding="utf-8"))
    for side in ("A", "B"):
        _, x, y, _ = data["traces"][side][-1]
        assert twin_motion.poses[side][-1][:2] == pytest.approx([x, y], abs=1e-9)
        after = twin_motion.times >= twin_motion.stop_time[side]
        assert np.ptp(twin_motion.poses[side][after], axis=0) == pytest.approx(0.0, abs=1e-12)


def test_a_loop_holds_the_rest_poses_for_a_second(twin_motion):
    order = frame_order(twin_motion, fps=10.0)
    assert order[: twin_motion.frames] == list(range(twin_motion.frames))
    assert order[twin_motion.frames:] == [twin_motion.frames - 1] * 10


# ---- snapshots of the first and last frames ---------------------------------------------------


def render(motion, k: int, path: Path, *, rc: dict | None = None) -> Path:
    """Frame ``k`` with every text hidden and a fixed layout, saved as PNG."""
    with matplotlib.style.context("default"), matplotlib.rc_context(rc or {}):
        figure = CrashFigure(motion, dpi=DPI)
        try:
            for artist in figure.fig.findobj(Text):
                artist.set_visible(False)
            figure.ax.get_legend().set_visible(False)
            figure.fig.subplots_adjust(**MARGINS)
            pixels = figure.frame(k)
        finally:
            figure.close()
    Image.fromarray(pixels).save(path)
    return path


def rms(expected: Path, actual: Path) -> float:
    result = compare_images(str(expected), str(actual), tol=TOLERANCE, in_decorator=True)
    return 0.0 if result is None else float(result["rms"])


@pytest.fixture(scope="module")
def snapshots(twin_motion, tmp_path_factory) -> dict[str, Path]:
    frames = {"first": 0, "last": twin_motion.frames - 1}
    if UPDATE:
        for name, k in frames.items():
            fresh = render(twin_motion, k, tmp_path_factory.mktemp("snap") / f"{name}.png")
            shutil.copyfile(fresh, SNAPSHOTS[name])
    for path in SNAPSHOTS.values():
        if not path.exists():
            pytest.fail(f"no reference picture {path}; create it with "
                        "CRASHRECON_UPDATE_SNAPSHOTS=1 python -m pytest tests/test_animate.py")
    return SNAPSHOTS


@pytest.mark.parametrize("which", ["first", "last"])
def test_frame_matches_its_snapshot(twin_motion, snapshots, tmp_path, which):
    k = 0 if which == "first" else twin_motion.frames - 1
    actual = render(twin_motion, k, tmp_path / f"{which}.png")
    error = rms(snapshots[which], actual)
    assert error <= TOLERANCE, f"RMS {error:.3f} > {TOLERANCE}; see {actual}"


def test_snapshots_differ_where_the_vehicles_moved(twin_motion, snapshots, tmp_path):
    """The two references are not the same picture, and a middle frame matches neither:
    the comparison sees a vehicle move."""
    last = shutil.copyfile(snapshots["last"], tmp_path / "last.png")  # diffs land in tmp_path
    assert rms(snapshots["first"], last) > 5 * TOLERANCE
    middle = render(twin_motion, twin_motion.frames // 2, tmp_path / "middle.png")
    assert rms(snapshots["first"], middle) > TOLERANCE
    assert rms(snapshots["last"], middle) > TOLERANCE


def test_fonts_do_not_fail_the_snapshot(twin_motion, snapshots, tmp_path):
    rc = {"font.family": "monospace", "font.size": 15}
    actual = render(twin_motion, 0, tmp_path / "font.png", rc=rc)
    assert rms(snapshots["first"], actual) <= TOLERANCE


def test_last_snapshot_shows_both_vehicles(snapshots):
    image = np.asarray(Image.open(snapshots["last"]).convert("RGB")) / 255.0
    assert image.shape[:2] == (280, 320)
    for colour in COLOURS.values():
        rgb = np.array(matplotlib.colors.to_rgb(colour))
        assert np.any(np.all(np.abs(image - rgb) < 0.03, axis=-1)), f"no pixel of {colour}"


# ---- the command ------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def replay_record(report_inputs) -> Path:
    return report_inputs["replay"] / "replay.json"


def test_animate_writes_a_looping_gif(replay_record, tmp_path, capsys):
    out = tmp_path / "crash.gif"
    assert main(["animate", str(replay_record), "--out", str(out), "--fps", "4"]) == 0
    assert "frames" in capsys.readouterr().out
    with Image.open(out) as gif:
        assert gif.format == "GIF" and gif.size == (512, 448)
        assert gif.info.get("loop") == 0
        frames = gif.n_frames
    stop = max(json.loads(replay_record.read_text())["rest"][s]["time"] for s in ("A", "B"))
    # 4 frames per second from -LEAD_TIME to the last stop; the held end merges into one
    assert frames == pytest.approx((stop + LEAD_TIME) * 4 + 1, abs=1.5)


def test_animate_writes_mp4_with_the_video_extra(replay_record, tmp_path):
    pytest.importorskip("imageio_ffmpeg", reason="the 'video' extra is not installed")
    out = tmp_path / "crash.mp4"
    assert main(["animate", str(replay_record.parent), "--out", str(out), "--fps", "4"]) == 0
    head = out.read_bytes()[:12]
    assert head[4:8] == b"ftyp"  # an ISO media file


def test_mp4_without_the_extra_is_a_clear_exit_2(replay_record, tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)  # import fails: extra missing
    out = tmp_path / "crash.mp4"
    assert main(["animate", str(replay_record), "--out", str(out)]) == 2
    assert "pip install 'crashrecon[video]'" in capsys.readouterr().err
    assert not out.exists()


@pytest.mark.parametrize(("options", "message"), [
    (["--fps", "0"], "--fps 0: must be above 0"),
    (["--speed", "-1"], "--speed -1: must be above 0"),
    (["--out", "crash.avi"], "must end in .gif or .mp4"),
])
def test_bad_options_exit_2(replay_record, capsys, options, message):
    assert main(["animate", str(replay_record), *options]) == 2
    assert message in capsys.readouterr().err


@pytest.mark.broken_outputs
def test_records_without_a_case_exit_2(replay_record, tmp_path, capsys):
    record = json.loads(replay_record.read_text())
    del record["scenario_document"]
    no_document = tmp_path / "replay.json"
    no_document.write_text(json.dumps(record))
    assert main(["animate", str(no_document), "--out", str(tmp_path / "a.gif")]) == 2
    assert "key 'scenario_document' is missing" in capsys.readouterr().err
    record = json.loads(replay_record.read_text())
    record["parameters"]["V_A"] = "fast"
    bad_value = tmp_path / "bad" / "replay.json"
    bad_value.parent.mkdir()
    bad_value.write_text(json.dumps(record))
    assert main(["animate", str(bad_value), "--out", str(tmp_path / "a.gif")]) == 2
    assert "parameters.V_A = 'fast': expected a finite number" in capsys.readouterr().err
    nothing = tmp_path / "nothing" / "result.json"
    nothing.parent.mkdir()
    nothing.write_text(json.dumps({"partial": False, "parameters": None,
                                   "message": "no physically consistent sample"}))
    assert main(["animate", str(nothing), "--out", str(tmp_path / "a.gif")]) == 2
    assert "found no case" in capsys.readouterr().err
