"""A progress bar on stderr: counts, rate and time left; silent when not a terminal."""

from __future__ import annotations

import sys
import time
from typing import TextIO

WIDTH = 28


class ProgressBar:
    def __init__(self, stream: TextIO | None = None, *, enabled: bool | None = None) -> None:
        self.stream = stream or sys.stderr
        self.enabled = self.stream.isatty() if enabled is None else enabled
        self.stage: str | None = None
        self.stage_started = 0.0
        self.first_done = 0
        self.last_draw = 0.0

    def __call__(self, stage: str, done: int, total: int) -> None:
        if not self.enabled:
            return
        now = time.monotonic()
        if stage != self.stage:
            if self.stage is not None:
                self.stream.write("\n")
            self.stage, self.stage_started, self.first_done = stage, now, done
        elif now - self.last_draw < 0.1 and done < total:
            return
        self.last_draw = now
        fraction = min(1.0, done / total) if total else 1.0
        filled = int(round(fraction * WIDTH))
        elapsed = now - self.stage_started
        rate = (done - self.first_done) / elapsed if elapsed > 0 else 0.0
        left = (total - done) / rate if rate > 0 else float("nan")
        eta = f"{left:6.1f} s left" if left == left else "   ... s left"
        self.stream.write(f"\r{stage:<11}[{'#' * filled}{'.' * (WIDTH - filled)}] "
                          f"{done:>6}/{total:<6} {eta}")  # fmt: skip
        self.stream.flush()

    def close(self) -> None:
        if self.enabled and self.stage is not None:
            self.stream.write("\n")
            self.stream.flush()
            self.stage = None
