"""Progress on stderr through tqdm: one bar per stage, with counts, rate and time left.

The search reports progress as ``progress(stage, done, total)`` calls (identify.search.driver);
this adapter turns them into tqdm bars.  Silent when stderr is not a terminal.
"""

from __future__ import annotations

import sys

from tqdm import tqdm


class ProgressBar:
    def __init__(self, *, enabled: bool | None = None) -> None:
        self.enabled = sys.stderr.isatty() if enabled is None else enabled
        self.bar: tqdm | None = None

    def __call__(self, stage: str, done: int, total: int) -> None:
        if not self.enabled:
            return
        if self.bar is None or self.bar.desc != stage:
            self.close()
            self.bar = tqdm(total=total, initial=done, desc=stage, unit="case", leave=True,
                            mininterval=0.1, dynamic_ncols=True)
        if self.bar.total != total:
            self.bar.total = total
        self.bar.update(done - self.bar.n)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None
