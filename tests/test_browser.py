"""The report in a real browser: headless Chromium (Debian's ``chromium`` package) driven
by playwright, which downloads no browser of its own here.

It opens the page from a file with the network cut off, takes a screenshot (not blank,
both vehicles' colours in the animation), finds the answer table in the rendered page,
watches the animation move and stop on Pause, and requires that the console shows no
error and that no request leaves the file.  A machine without Chromium FAILS this test
(``.ci/run`` installs it): a report nobody checked in a browser is not done.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import numpy as np
import pytest
from crashrecon.tools.cli import main
from crashrecon.tools.render.plots import COLOURS
from PIL import Image

CHROMIUM = os.environ.get("CRASHRECON_CHROMIUM", "/usr/bin/chromium")
# the flags this machine's closed network needs (no sandbox as root, no background traffic)
FLAGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync"]
VIEWPORT = {"width": 1100, "height": 1400}  # [px]
SCREENSHOT = Path(os.environ.get("CRASHRECON_SCREENSHOT_DIR", "")) if os.environ.get(
    "CRASHRECON_SCREENSHOT_DIR") else None  # keep the screenshots there, to look at them


def chromium() -> str:
    path = shutil.which(CHROMIUM) or shutil.which("chromium")
    if path is None:
        pytest.fail(f"Chromium not found at {CHROMIUM} nor on PATH: the browser test needs "
                    "Debian's package (apt-get install chromium; .ci/run installs it)")
    return path


@pytest.fixture(scope="module")
def report(report_inputs, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("browser") / "report.html"
    folders = [str(report_inputs[k]) for k in ("identify", "posterior", "replay")]
    assert main(["report", *folders, "--out", str(out)]) == 0
    return out


@pytest.fixture(scope="module")
def browser_run(report, tmp_path_factory):
    """Load the page once; gather the console, page errors, requests and what the tests
    read from the rendered page."""
    from playwright.sync_api import sync_playwright

    executable = chromium()
    shots = SCREENSHOT or tmp_path_factory.mktemp("screenshots")
    shots.mkdir(parents=True, exist_ok=True)
    seen: dict = {"console": [], "errors": [], "requests": [], "failed": []}
    with sync_playwright() as playwright:
        context = playwright.chromium.launch_persistent_context(
            str(tmp_path_factory.mktemp("profile")),  # a fresh --user-data-dir
            executable_path=executable, headless=True, args=FLAGS, viewport=VIEWPORT,
            offline=True)
        try:
            page = context.new_page()
            page.on("console", lambda m: seen["console"].append((m.type, m.text)))
            page.on("pageerror", lambda e: seen["errors"].append(str(e)))
            page.on("request", lambda r: seen["requests"].append(r.url))
            page.on("requestfailed", lambda r: seen["failed"].append(r.url))
            page.goto(report.as_uri(), wait_until="load")
            page.wait_for_timeout(400)
            seen["answer"] = page.inner_text("#answer")
            seen["answer_visible"] = page.is_visible("#answer")
            seen["clock"] = [page.inner_text("#clock")]
            page.wait_for_timeout(600)
            seen["clock"].append(page.inner_text("#clock"))
            page.screenshot(path=str(shots / "report_top.png"))
            page.locator("#player svg").screenshot(path=str(shots / "player.png"))
            page.click("#play")  # pause
            paused = page.inner_text("#clock")
            page.wait_for_timeout(500)
            seen["paused"] = (paused, page.inner_text("#clock"), page.inner_text("#play"))
            page.fill("#time", "0")  # the slider to the first frame
            seen["slider_start"] = page.inner_text("#clock")
            seen["title"] = page.title()
            page.emulate_media(media="print")  # the print style sheet hides the controls
            seen["print"] = (page.is_visible(".controls"), page.is_visible("#answer"),
                             page.inner_text("#clock"))
        finally:
            context.close()
    seen["shots"] = shots
    return seen


def test_no_console_errors_and_nothing_fetched(browser_run, report):
    errors = [text for kind, text in browser_run["console"] if kind in ("error", "warning")]
    assert errors == [] and browser_run["errors"] == [], (errors, browser_run["errors"])
    assert browser_run["failed"] == []
    outside = [u for u in browser_run["requests"] if not u.startswith(("file:", "data:"))]
    assert outside == [], outside


def test_answer_table_is_rendered(browser_run):
    assert browser_run["answer_visible"]
    text = browser_run["answer"]
    assert "median" in text and "90 % interval" in text
    assert "speed of A before the impact" in text and "m/s" in text and "km/h" in text
    assert browser_run["title"] == "twin: reconstruction report"


def test_screenshot_is_not_blank(browser_run):
    image = np.asarray(Image.open(browser_run["shots"] / "report_top.png").convert("RGB"))
    assert image.shape[:2] == (VIEWPORT["height"], VIEWPORT["width"])
    ink = np.any(image < 200, axis=-1).mean()
    assert 0.02 < ink < 0.6, f"{ink:.1%} of the pixels are ink"
    assert image.reshape(-1, 3).std(axis=0).min() > 10


def test_animation_shows_both_vehicles_and_plays(browser_run):
    player = np.asarray(Image.open(browser_run["shots"] / "player.png").convert("RGB"))
    player = player.astype(float)
    for side, colour in COLOURS.items():
        rgb = np.array([int(colour[i:i + 2], 16) for i in (1, 3, 5)], dtype=float)
        # the bodies are drawn at 60 % opacity over a near-white ground
        tinted = 0.6 * rgb + 0.4 * 251.0
        near = np.all(np.abs(player - tinted) < 20, axis=-1).sum()
        assert near > 50, f"vehicle {side}: only {near} pixels of its colour"
    first, later = browser_run["clock"]
    assert first != later, f"the clock did not move: {first!r}"
    before, after, label = browser_run["paused"]
    assert before == after and label == "Play"
    assert browser_run["slider_start"].startswith("t = -0.50 s")


def test_print_hides_the_controls(browser_run):
    controls, answer, _ = browser_run["print"]
    assert not controls and answer
