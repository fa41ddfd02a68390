"""The identification checkpoint store: round trip, and no silent loss of an interrupted run."""

from __future__ import annotations

import numpy as np
import pytest
from crashrecon.tools.checkpoint import FileCheckpoint
from crashrecon.tools.output import UsageError

MANIFEST = {"seed": 0, "samples": 256}


def test_saved_arrays_come_back_exactly(tmp_path):
    store = FileCheckpoint(tmp_path, MANIFEST, resume=False)
    value = {"costs": np.array([0.5, np.inf]), "message": np.array("done")}
    store.save("sampling-0000", value)
    again = FileCheckpoint(tmp_path, MANIFEST, resume=True)
    loaded = again.load("sampling-0000")
    assert np.array_equal(loaded["costs"], value["costs"]) and str(loaded["message"]) == "done"
    assert again.load("sampling-0001") is None


def test_a_new_run_does_not_silently_discard_an_interrupted_one(tmp_path):
    FileCheckpoint(tmp_path, MANIFEST, resume=False).save("start-00", {"cost": np.array(1.0)})
    with pytest.raises(UsageError, match=r"checkpoint of an interrupted run; add --resume .* "
                       r"or --restart to discard it"):
        FileCheckpoint(tmp_path, MANIFEST, resume=False)
    fresh = FileCheckpoint(tmp_path, MANIFEST, resume=False, restart=True)
    assert fresh.load("start-00") is None


def test_resume_without_a_checkpoint_is_refused(tmp_path):
    with pytest.raises(UsageError, match="--resume found no checkpoint"):
        FileCheckpoint(tmp_path, MANIFEST, resume=True)
