"""The records a report is made of: which command wrote each JSON file, and its pictures.

A record's kind comes from a ``kind`` or ``schema`` key when it has one, else from
the keys only that command writes; a file of no known kind is a ``UsageError``
(exit 2) naming the file, never a guess.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from crashrecon.tools.output import UsageError, read_json

# file names each command writes, in the order the report shows them
RECORD_FILES = {
    "identify": "result.json",
    "posterior": "posterior.json",
    "replay": "replay.json",
    "sensitivity": "sensitivity.json",
}
PICTURES = {
    "identify": (("reconstruction.png", "Reconstruction: the best case after sampling and "
                  "after refinement over the measured rest positions"),),
    "posterior": (("posterior.png", "Corner plot of the posterior draws"),
                  ("rest_cloud.png", "Rest positions of posterior draws over the measured ones")),
    "replay": (("replay.png", "Replay: the simulated case over the measured rest positions"),),
    "sensitivity": (("rest_positions.png", "Rest positions of every variation over the "
                     "tolerance rectangles"),
                    ("cost.png", "Normalised cost (eq. 6) against the variation")),
}  # fmt: skip
DRAWS = "draws.csv"  # the posterior's kept draws, beside posterior.json (the speeds figure)
KNOWN = tuple(RECORD_FILES)
DECLARED = {"identify": ("identif", "result"), "posterior": ("posterior",),
            "replay": ("replay",), "sensitivity": ("sensitivity",)}  # words of a kind/schema key


@dataclass(frozen=True)
class Record:
    kind: str  # one of KNOWN
    path: Path
    data: dict
    pictures: list[tuple[Path, str]] = field(default_factory=list)  # (file, caption) found
    draws: Path | None = None  # a posterior's draws.csv beside it, when there is one


def kind_of(data: dict, path: Path) -> str:
    """Which command wrote ``data`` (read from ``path``), or a ``UsageError``."""
    declared = data.get("kind", data.get("schema"))
    if isinstance(declared, str):
        name = declared.lower()  # "posterior", "crashrecon/posterior@1", "identification"
        for kind, words in DECLARED.items():
            if any(word in name for word in words):
                return kind
        raise UsageError(f"{path}: kind {declared!r} is not one that 'crashrecon report' "
                         f"knows (it reads {', '.join(KNOWN)})")  # fmt: skip
    if "diagnostics" in data and "exceedance" in data:
        return "posterior"
    if data.get("study") in ("cost", "reidentify") and "rows" in data:
        return "sensitivity"
    if "evidence_set" in data or ("parameters" in data and data.get("parameters") is None
                                  and "message" in data):  # fmt: skip
        return "identify"  # a run that found nothing writes parameters: null and a message
    if {"parameters", "impact", "rest", "measured_rest"} <= data.keys():
        return "replay"
    raise UsageError(f"{path}: not a record 'crashrecon report' knows: none of the keys of "
                     f"{', '.join(KNOWN)} (it has {', '.join(sorted(data)[:8]) or 'no keys'})")


def _record(path: Path) -> Record:
    data = read_json(path, "record")
    kind = kind_of(data, path)
    pictures = [(path.parent / name, caption) for name, caption in PICTURES[kind]
                if (path.parent / name).is_file()]  # fmt: skip
    draws = path.parent / DRAWS if kind == "posterior" else None
    return Record(kind=kind, path=path, data=data, pictures=pictures,
                  draws=draws if draws is not None and draws.is_file() else None)


def load_records(paths: list[str]) -> list[Record]:
    """The records of output folders or JSON files, in the order given (folders: every
    known record file inside, in the report's order)."""
    records = []
    for text in paths:
        path = Path(text)
        if path.is_dir():
            found = [path / name for name in RECORD_FILES.values() if (path / name).is_file()]
            if not found:
                others = sorted(p.name for p in path.glob("*.json"))
                raise UsageError(f"{path}: no record 'crashrecon report' knows in this folder "
                                 f"(looked for {', '.join(RECORD_FILES.values())}"
                                 + (f"; found {', '.join(others)}" if others else "")
                                 + ")")  # fmt: skip
            records += [_record(p) for p in found]
        elif path.is_file():
            records.append(_record(path))
        else:
            raise UsageError(f"{path}: no such file or folder")
    return records
