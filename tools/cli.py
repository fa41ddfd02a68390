"""The ``crashrecon`` command: one sub-command per module of ``tools.commands``.

Errors a user can cause (a bad scenario, a bad option value) end with one
clear message on stderr and exit code 2, never a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from crashrecon.sim.scenario import ScenarioError
from crashrecon.tools.output import UsageError, set_command_line

# each module defines NAME, HELP, add_arguments(parser) and run(args) -> int
COMMANDS = ("replay", "identify", "posterior", "calibrate", "momentum", "massprops", "sensitivity",
            "check", "report", "animate", "verify", "compare")


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The argument parser; with ``only``, just that sub-command is imported (fast start:
    the other commands pull in scipy and matplotlib)."""
    parser = argparse.ArgumentParser(
        prog="crashrecon",
        description="Reconstruct a two-vehicle collision from the vehicles' rest positions.",
    )
    parser.add_argument("--version", action="version", version=f"crashrecon {version()}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMANDS if only is None else (only,):
        try:
            module = importlib.import_module(f"crashrecon.tools.commands.{name}")
        except ModuleNotFoundError as exc:
            if exc.name == f"crashrecon.tools.commands.{name}":
                continue  # a command not built yet is absent, not broken
            raise
        # help strings are %-formatted by argparse, descriptions are not: escape only the former
        command = sub.add_parser(module.NAME, help=module.HELP.replace("%", "%%"),
                                 description=module.HELP)
        module.add_arguments(command)
        command.set_defaults(run=module.run)
    return parser


def version() -> str:
    from crashrecon.tools.output import crashrecon_version

    return crashrecon_version()


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    set_command_line(argv)
    chosen = next((a for a in argv if not a.startswith("-")), None)
    parser = build_parser(chosen if chosen in COMMANDS else None)
    args = parser.parse_args(argv)
    try:
        return int(args.run(args) or 0)
    except ScenarioError as exc:
        for problem in exc.problems:
            print(f"error: {problem}", file=sys.stderr)
        return 2
    except UsageError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
