"""A calibration in one file: ``crashrecon calibrate``'s output folder as compressed JSON lines.

``crashrecon calibrate --out DIR`` writes DIR/calibration.json (the summary, the options and
every twin's record), DIR/twins/manifest.json (the inputs a ``--resume`` must match) and one
DIR/twins/twin-NNNNN.json per finished twin, which repeat the twins of calibration.json.
A pack keeps all of it once, gzip-compressed:

* line 1, the header: calibration.json without its ``twins``, plus ``"pack"``:
  ``{"format": "crashrecon/calibration-pack/1", "twins": N, "keys": [...],
  "manifest": {...}}`` (``keys``: calibration.json's top-level keys in their order,
  ``twins`` among them; ``manifest``: twins/manifest.json);
* lines 2 to N + 1: the twins' records, one JSON object a line, in calibration.json's order
  (by index).

``unpack_folder`` writes the folder back (the same JSON text, byte for byte, as the command
writes), so ``crashrecon calibrate --resume`` continues from the packed twins;
``pack_folder`` refuses a folder whose twin files and calibration.json disagree (a run
killed before it wrote calibration.json: resume it first). The compressed bytes depend on
the content alone (no time stamp or file name in the gzip header).
"""

from __future__ import annotations

import gzip
import io
import json
from pathlib import Path
from typing import Any

from crashrecon.tools.output import UsageError, write_atomic, write_json

PACK_FORMAT = "crashrecon/calibration-pack/1"
RECORD = "calibration.json"
TWINS = "twins"  # the folder of the twin files, and calibration.json's key of the twins
MANIFEST = "manifest.json"


def twin_file(folder: Path, index: int) -> Path:
    """Where ``crashrecon calibrate`` keeps twin ``index`` in its output folder."""
    return folder / TWINS / f"twin-{index:05d}.json"


def manifest_text(manifest: dict[str, Any]) -> str:
    """twins/manifest.json as ``tools.checkpoint.claim_folder`` writes and compares it."""
    return json.dumps(manifest, sort_keys=True, indent=1)


def pack_lines(record: dict[str, Any], manifest: dict[str, Any]) -> list[str]:
    """The pack's lines (without newlines) of a calibration.json record and its manifest."""
    twins = record[TWINS]
    header = {"pack": {"format": PACK_FORMAT, "twins": len(twins), "keys": list(record),
                       "manifest": manifest},
              **{k: v for k, v in record.items() if k != TWINS}}
    return [json.dumps(x, separators=(",", ":"), allow_nan=False) for x in (header, *twins)]


def write_pack(path: str | Path, record: dict[str, Any], manifest: dict[str, Any]) -> None:
    """The pack of ``record`` (calibration.json's content) and ``manifest``, atomically."""
    text = "".join(line + "\n" for line in pack_lines(record, manifest))
    buffer = io.BytesIO()
    with gzip.GzipFile(filename="", mode="wb", fileobj=buffer, compresslevel=9, mtime=0) as out:
        out.write(text.encode())
    write_atomic(Path(path), buffer.getvalue())


def read_pack(path: str | Path) -> tuple[dict[str, Any], dict[str, Any]]:
    """(calibration.json's record, twins in place; the manifest) of a pack."""
    try:
        with gzip.open(path, "rt", encoding="utf-8") as handle:
            lines = [json.loads(line) for line in handle if line.strip()]
    except (OSError, EOFError, ValueError) as exc:
        raise UsageError(f"{path}: not a readable calibration pack: {exc}") from None
    header = lines[0] if lines and isinstance(lines[0], dict) else {}
    pack = header.pop("pack", None)
    if not isinstance(pack, dict) or pack.get("format") != PACK_FORMAT:
        raise UsageError(f"{path}: not a calibration pack (no {PACK_FORMAT} header)")
    twins = lines[1:]
    if len(twins) != pack["twins"] or not all(isinstance(t, dict) and "index" in t
                                              for t in twins):
        raise UsageError(f"{path}: the header announces {pack['twins']} twins, the file holds "
                         f"{len(twins)} twin records")
    record = {key: twins if key == TWINS else header[key] for key in pack["keys"]}
    return record, pack["manifest"]


def pack_folder(folder: str | Path, path: str | Path) -> dict[str, Any]:
    """Pack ``crashrecon calibrate``'s output folder into ``path``; the record packed."""
    folder = Path(folder)
    try:
        record = json.loads((folder / RECORD).read_text(encoding="utf-8"))
        manifest = json.loads((folder / TWINS / MANIFEST).read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise UsageError(f"{folder}: not a finished calibration folder: {exc}") from None
    on_disk = sorted((folder / TWINS).glob("twin-*.json"))
    files = [json.loads(p.read_text(encoding="utf-8")) for p in on_disk]
    if files != record[TWINS]:
        raise UsageError(f"{folder}: its {len(files)} twin files are not the "
                         f"{len(record[TWINS])} twins of {RECORD} (a run stopped before it "
                         "wrote it, or one given fewer --twins than the folder holds?): finish "
                         "it with crashrecon calibrate --resume, then pack")
    write_pack(path, record, manifest)
    return record


def unpack_folder(path: str | Path, folder: str | Path) -> dict[str, Any]:
    """Write a pack back as the output folder ``crashrecon calibrate --resume`` continues."""
    folder = Path(folder)
    if (folder / RECORD).exists() or any((folder / TWINS).glob("*.json")):
        raise UsageError(f"{folder}: holds a calibration already; unpack into a new folder")
    record, manifest = read_pack(path)
    for twin in record[TWINS]:
        write_json(twin_file(folder, int(twin["index"])), twin)
    write_atomic(folder / TWINS / MANIFEST, manifest_text(manifest).encode())
    write_json(folder / RECORD, record)
    return record

