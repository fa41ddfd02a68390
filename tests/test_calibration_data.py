"""The calibrations kept in data/ (issue 27): whole records, and the ones the documents state.

data/calibration_<budget>_<case>.jsonl.gz are packs of ``crashrecon calibrate`` output
folders (tools.calibration_pack, data/README.md); docs/calibration.md (the nested sampler)
and docs/calibration_emcee.md are written from them by tools/studies/calibration.py. Here the
library's own summary (``identify.checks.calibration.summarise_calibration``) is recomputed
from the packed twins and held against the summary packed with them and against the
coverage counts the documents print.
"""

from __future__ import annotations

import gzip
import json
import re
from pathlib import Path

import pytest
from crashrecon.identify.checks.calibration import OVERCONFIDENT, TOO_WIDE, summarise_calibration
from crashrecon.tools.calibration_pack import PACK_FORMAT, read_pack
from schemas import assert_valid_output

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "data"
PACKS = sorted(DATA.glob("calibration_*.jsonl.gz"))
DOCUMENTS = {"nested": ROOT / "docs" / "calibration.md",
             "emcee": ROOT / "docs" / "calibration_emcee.md",
             "importance": ROOT / "docs" / "calibration_importance.md"}
TWINS = {"calibration_nested_jari1.jsonl.gz": 100, "calibration_nested_tbone.jsonl.gz": 300,
         "calibration_emcee_jari1.jsonl.gz": 13, "calibration_emcee_tbone.jsonl.gz": 18,
         "calibration_importance_jari1.jsonl.gz": 300,
         "calibration_importance_tbone.jsonl.gz": 300}
# what summarise_calibration and the document read of each twin
TWIN_KEYS = {"index", "redraws", "truth", "exact_rest", "measured_rest", "posterior", "ranks",
             "rank_draws", "covered", "fit", "convergence", "identification", "timings"}
LEVELS = ("50", "90", "95")
MARKS = {OVERCONFIDENT: " (low)", TOO_WIDE: " (high)"}


def budget_of(path: Path) -> str:
    return path.name.split("_")[1]  # calibration_nested_tbone.jsonl.gz -> nested


def test_data_holds_the_four_calibrations():
    assert {p.name: len(read_pack(p)[0]["twins"]) for p in PACKS} == TWINS


@pytest.mark.parametrize("path", PACKS, ids=lambda p: p.name)
def test_every_line_is_a_record_and_the_twins_are_0_to_n_minus_1(path):
    text = gzip.decompress(path.read_bytes()).decode("utf-8")
    # references name files of this repository, not the folder outside it (spelt in two
    # pieces so that a search of the repository for that folder's name finds nothing)
    assert "shared" + "/" not in text
    lines = text.splitlines()
    header = json.loads(lines[0])
    assert header["pack"]["format"] == PACK_FORMAT and header["kind"] == "calibration"
    twins = [json.loads(line) for line in lines[1:]]
    assert len(twins) == header["pack"]["twins"] == header["twins_done"]
    assert [t["index"] for t in twins] == list(range(len(twins)))
    for twin in twins:
        assert TWIN_KEYS <= set(twin), (twin["index"], TWIN_KEYS - set(twin))
        free = set(twin["ranks"])
        assert len(free) == 11 and free == set(twin["covered"]) == set(twin["posterior"])
        assert free <= set(twin["truth"]) and free == set(twin["identification"]["parameters"])
        assert all(set(twin["covered"][name]) == set(LEVELS) for name in free)
    record, manifest = read_pack(path)
    assert record["twins"] == twins and manifest == header["pack"]["manifest"]
    assert record["twins_requested"] >= record["twins_done"]
    assert record["partial"] == (record["twins_done"] < record["twins_requested"])
    assert_valid_output(record, path.name)  # calibration.json's schema


@pytest.mark.parametrize("path", PACKS, ids=lambda p: p.name)
def test_the_packed_summary_is_the_librarys_summary_of_the_packed_twins(path):
    record, _ = read_pack(path)
    assert summarise_calibration(record["twins"]) == record["calibration"]


def case_section(document: str, scenario_name: str) -> str:
    start = document.index(f"\n## {scenario_name} (`")
    end = document.find("\n## ", start + 1)
    return document[start:] if end < 0 else document[start:end]


@pytest.mark.parametrize("path", PACKS, ids=lambda p: p.name)
def test_the_documents_coverage_counts_are_the_packed_twins(path):
    record, _ = read_pack(path)
    summary = summarise_calibration(record["twins"])
    n = summary["twins"]
    section = case_section(DOCUMENTS[budget_of(path)].read_text(), record["scenario_name"])
    assert f"packed in `data/{path.name}`" in section
    table = section.split("Coverage of the central intervals", 1)[1]
    cell = r" (\d+)/(\d+)((?: \(low\)| \(high\))?) \|"
    shown = {m[0]: m[1:] for m in re.findall(r"^\| (\w+) \|" + cell * 3, table, re.MULTILINE)}
    assert set(shown) == set(summary["parameters"])  # the 11 free parameters, each once
    for name, cells in shown.items():
        coverage = summary["parameters"][name]["coverage"]
        expected = []
        for label in LEVELS:
            c = coverage[label]
            expected += [str(c["covered"]), str(n), MARKS.get(c["verdict"], "")]
        assert list(cells) == expected, name
    converged = re.search(r"converged posteriors \([^)]*\): (\d+) of (\d+);", section)
    assert converged and converged.groups() == (str(summary["converged"]), str(n))


@pytest.mark.parametrize("document", sorted(ROOT.glob("docs/calibration*.md")),
                         ids=lambda p: p.name)
def test_the_data_files_the_calibration_documents_cite_exist(document):
    text = document.read_text()
    cited = {m[1] for m in re.finditer(r"\bdata/([\w.-]*\w)(?![\w<])", text)}
    assert cited or document.name.startswith("calibration_findings_jari1")
    assert [name for name in sorted(cited) if not (DATA / name).is_file()] == []
