"""The ``spacearm`` command line: parses, looks the command up, reports errors.

Each command lives in ``spacearm/commands/NAME.py`` with ``HELP`` (one line),
``add_arguments(parser)`` and ``run(args) -> int``.  An input error
(:class:`~spacearm.validation.SpacearmError`, or a bad argument) prints one
line on stderr and exits with code 2; nothing is left half-written.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from spacearm.validation import SpacearmError

COMMANDS = ("simulate", "reproduce", "tune", "mission", "robot")


def one_line(exc: BaseException | str) -> str:
    """An error message on one line (whitespace runs, newlines included, as one space)."""
    return " ".join(str(exc).split())


def scenario_error(exc: BaseException) -> str:
    """A scenario loader's message on one line, without the generic ``scenario: ``
    prefix (the command names its own option)."""
    msg = one_line(exc)
    return msg[len("scenario: "):] if msg.startswith("scenario: ") else msg


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, exit code 2
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        raise SystemExit(2)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="spacearm",
        description="Control of space manipulators for active debris removal: simulate a "
                    "controller, reproduce the paper, tune NSMCTC, fly the capture mission.",
        epilog="Run 'spacearm COMMAND --help' for the options of a command.")
    from spacearm import __version__
    parser.add_argument("--version", action="version", version=f"spacearm {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name in COMMANDS:
        mod = importlib.import_module(f"spacearm.commands.{name}")
        p = sub.add_parser(name, help=mod.HELP, description=mod.__doc__,
                           formatter_class=argparse.RawDescriptionHelpFormatter)
        mod.add_arguments(p)
        p.set_defaults(_run=mod.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "_run", None):
        parser.print_help()
        return 2
    try:
        return int(args._run(args) or 0)
    except SpacearmError as exc:
        sys.stderr.write(f"spacearm {args.command}: error: {one_line(exc)}\n")
        return 2
    except KeyboardInterrupt:
        sys.stderr.write(f"spacearm {args.command}: interrupted\n")
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
