"""Where long runs keep their finished work: the store a resume reads back.

The identification and both samplers save each finished piece of work under a
key and look it up again on a resume; the command layer passes a store that
writes the output folder (``tools/checkpoint.py``), library callers pass none.
"""

from __future__ import annotations

from typing import Any, Protocol


class Checkpoint(Protocol):
    """Key-value store of finished work, so an interrupted run can resume."""

    def load(self, key: str) -> dict[str, Any] | None: ...

    def save(self, key: str, value: dict[str, Any]) -> None: ...


class NoCheckpoint:
    def load(self, key: str) -> dict[str, Any] | None:
        return None

    def save(self, key: str, value: dict[str, Any]) -> None:
        pass
