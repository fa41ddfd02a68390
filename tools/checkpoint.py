"""Checkpoints of an identification in its output folder, for ``--resume``.

Each finished piece of work (a chunk of samples, a finished Nelder-Mead
start) is one ``.npz`` file, written atomically; a manifest records the
inputs, and a resume with other inputs is refused rather than mixed.
"""

from __future__ import annotations

import io
import json
import shutil
from pathlib import Path
from typing import Any

import numpy as np

from tools.output import UsageError, write_atomic

FOLDER = "checkpoint"


class FileCheckpoint:
    def __init__(
        self, out: Path, manifest: dict[str, Any], *, resume: bool, restart: bool = False
    ) -> None:
        self.folder = out / FOLDER
        text = json.dumps(manifest, sort_keys=True, indent=1)
        manifest_path = self.folder / "manifest.json"
        if resume:
            if not manifest_path.exists():
                raise UsageError(f"{out}: --resume found no checkpoint to resume from")
            if manifest_path.read_text() != text:
                raise UsageError(f"{manifest_path}: the checkpoint was made with other inputs "
                                 "(scenario, bounds, seed, samples or options); run without "
                                 "--resume or choose another --out")  # fmt: skip
        else:
            if manifest_path.exists() and not restart:
                raise UsageError(
                    f"{self.folder}: holds the checkpoint of an interrupted run; add --resume "
                    "to continue it, or --restart to discard it"
                )
            shutil.rmtree(self.folder, ignore_errors=True)
            write_atomic(manifest_path, text.encode())

    def load(self, key: str) -> dict[str, Any] | None:
        path = self.folder / f"{key}.npz"
        if not path.exists():
            return None
        with np.load(path, allow_pickle=False) as data:
            return {name: data[name] for name in data.files}

    def save(self, key: str, value: dict[str, Any]) -> None:
        buffer = io.BytesIO()
        np.savez(buffer, **value)
        write_atomic(self.folder / f"{key}.npz", buffer.getvalue())

    def discard(self) -> None:
        shutil.rmtree(self.folder, ignore_errors=True)
