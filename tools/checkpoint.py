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
from crashrecon.tools.output import UsageError, write_atomic

FOLDER = "checkpoint"


def claim_folder(folder: Path, manifest: dict[str, Any], *, resume: bool, restart: bool,
                 saved: str, pieces: str, inputs: str) -> None:
    """Make ``folder`` the store of this run's finished pieces, or refuse with a UsageError.

    ``--resume`` needs a manifest equal to ``manifest`` (other inputs are refused, never
    mixed); a fresh run refuses a folder holding ``pieces`` unless ``restart``, then
    empties it and writes the manifest.  ``saved`` names the stored thing in the
    messages ("checkpoint", "finished twins"), ``inputs`` what the manifest records.
    """
    text = json.dumps(manifest, sort_keys=True, indent=1)
    path = folder / "manifest.json"
    if resume:
        if not path.exists():
            raise UsageError(f"{folder.parent}: --resume found no {saved} to resume from")
        if path.read_text() != text:
            raise UsageError(f"{path}: the {saved} here came from other inputs ({inputs}); "
                             "run without --resume or choose another --out")
        return
    if any(folder.glob(pieces)) and not restart:
        raise UsageError(f"{folder}: holds the {saved} of an interrupted run; add --resume "
                         "to continue that run, or --restart to discard it")
    shutil.rmtree(folder, ignore_errors=True)
    write_atomic(path, text.encode())


class FileCheckpoint:
    def __init__(
        self, out: Path, manifest: dict[str, Any], *, resume: bool, restart: bool = False
    ) -> None:
        self.folder = out / FOLDER
        claim_folder(self.folder, manifest, resume=resume, restart=restart, saved="checkpoint",
                     pieces="*", inputs="scenario, bounds, seed, samples or options")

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
