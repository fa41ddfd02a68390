"""crashrecon report: one self-contained HTML page from the records of a reconstruction."""

from __future__ import annotations

import argparse
import shlex
import time
from pathlib import Path

from crashrecon.tools.output import provenance, write_atomic
from crashrecon.tools.render.inputs import load_records

NAME = "report"
HELP = ("One self-contained HTML page (the answer, the case, the method, the figures, the crash "
        "animated, the provenance) from output folders or records of identify, posterior, replay "
        "and sensitivity.")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("paths", nargs="+", metavar="PATH",
                        help="output folders or JSON records (result.json, posterior.json, "
                        "replay.json, sensitivity.json)")
    parser.add_argument("--out", default=None, metavar="FILE.html",
                        help="the page (default report.html in the first folder)")


def run(args: argparse.Namespace) -> int:
    started = time.perf_counter()
    records = load_records(args.paths)
    first = Path(args.paths[0])
    out = Path(args.out) if args.out else (first if first.is_dir() else first.parent) / (
        "report.html")
    from crashrecon.tools.render.report import report_html

    command = shlex.join(provenance(scenario_path=None, scenario_sha256=None)["command_line"])
    html = report_html(records, report_command=command)
    data = html.encode("utf-8")
    write_atomic(out, data)
    print(f"wrote {out} ({len(data)} bytes, {len(records)} record(s)) in "
          f"{time.perf_counter() - started:.1f} s")
    return 0
