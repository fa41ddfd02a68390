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


def test_a_nested_run_comes_back_from_a_file_checkpoint(tmp_path):
    # dynesty's results hold per-iteration dicts (proposal_stats): saved as JSON text, so the
    # checkpoint loads without pickle and the runs merge again as they were
    from crashrecon.identify.posterior.nested import NestedRun

    results = {"logl": np.array([-3.0, -2.0]), "samples_u": np.array([[0.1], [0.2]]),
               "niter": 2, "proposal_stats": [{"n_accept": np.int64(3)}, {"n_accept": 5}]}
    store = FileCheckpoint(tmp_path, {"run": 1}, resume=False)
    store.save("nested-run-000", NestedRun(results, 40, 1.5).to_saved())
    back = NestedRun.from_saved(FileCheckpoint(tmp_path, {"run": 1}, resume=True)
                                .load("nested-run-000"))
    assert back.results["proposal_stats"] == [{"n_accept": 3}, {"n_accept": 5}]
    assert np.array_equal(back.results["samples_u"], results["samples_u"])
    assert back.results["niter"] == 2 and back.evaluations == 40 and back.wall_s == 1.5
