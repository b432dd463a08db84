"""The ``spacearm`` command line: parses, looks the command up, reports errors.

Each command lives in ``spacearm/commands/NAME.py`` with ``HELP`` (one line),
``add_arguments(parser)`` and ``run(args) -> int``.  The contract, for every
command:

* exit 0: done; 1: a run failed (diverged, left its safe region), its files
  are still written and the reason goes to stderr; or the runs were made but
  their files could not be written (a full disk, an output directory that
  became read-only): one line, nothing in ``--out`` changed; 2: an input error (a bad
  option, scenario file or key, output path, or work above a limit), one line
  on stderr naming the option or the file and key, nothing written;
  130 / 143: interrupted by SIGINT / SIGTERM, nothing written.
* Outputs go through :mod:`spacearm.output` (all at once or not at all; a
  directory that did not exist is created only with the results; nothing
  in ``--out`` but same-name regular files is ever replaced; child processes
  end with the command).
* Warnings of numpy and matplotlib are not printed (where one carries meaning,
  the code that evaluates it turns it into an error naming the key).
"""

from __future__ import annotations

import argparse
import gc
import importlib
import sys
import warnings

from spacearm.validation import SpacearmError

COMMANDS = ("simulate", "reproduce", "tune", "mission", "campaign", "robot", "warmup")
USAGE = f"usage: spacearm [--version] [--help] {{{','.join(COMMANDS)}}} ..."


def one_line(exc: BaseException | str) -> str:
    """An error message on one line (whitespace runs, newlines included, as one
    space; other control characters escaped)."""
    text = " ".join(str(exc).split())
    return "".join(ch if ch.isprintable() else repr(ch)[1:-1] for ch in text)


def scenario_error(exc: BaseException) -> str:
    """A scenario loader's message on one line, without the generic ``scenario: ``
    prefix (the command names its own option)."""
    msg = one_line(exc)
    return msg[len("scenario: "):] if msg.startswith("scenario: ") else msg


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, exit code 2
        sys.stderr.write(f"{self.prog}: error: {one_line(message)}\n")
        raise SystemExit(2)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="spacearm",
        description="Control of space manipulators for active debris removal: simulate a "
                    "controller, reproduce the paper, tune NSMCTC, fly the capture mission, run "
                    "Monte Carlo campaigns.",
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


# errors that, escaping a command, come from its input (a path, a value, a file)
_INPUT_ERRORS = (RecursionError, OverflowError, MemoryError, UnicodeError, OSError)


def _quiet_unraisable(unraisable) -> None:
    """An exception in a finaliser (``Exception ignored in ...``) is not the
    user's business: an interrupt that lands while numba's compiler is
    building an llvmlite object leaves one whose ``__del__`` fails.  The
    command's own one-line message is what the user reads."""


def _ignore_file_size_signal() -> None:
    """Past a file-size limit (``RLIMIT_FSIZE``) the kernel sends SIGXFSZ, whose
    default action kills the process (core dump) with the stage left behind;
    ignored, the write fails with ``EFBIG`` instead, which the command reports
    as a full disk (one line, exit code 1, the stage removed)."""
    import signal

    if hasattr(signal, "SIGXFSZ"):
        try:
            signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        except ValueError:   # not the main thread
            pass


def _interrupt_of(exc: BaseException, kind: type) -> BaseException | None:
    """The first exception of type ``kind`` in ``exc``'s chain of causes and
    contexts (``exc`` itself included), or None."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, kind):
            return exc
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return None


def main(argv: list[str] | None = None) -> int:
    from spacearm.output import (
        CommandFailed,
        Interrupted,
        end_children,
        full_cause,
        is_full,
        signals,
    )

    sys.unraisablehook = _quiet_unraisable
    _ignore_file_size_signal()
    argv = sys.argv[1:] if argv is None else list(argv)
    if not argv:
        sys.stderr.write(USAGE + " (spacearm --help for the commands)\n")
        return 2
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "_run", None):
        sys.stderr.write(USAGE + " (spacearm --help for the commands)\n")
        return 2
    prefix = f"spacearm {args.command}"
    try:
        try:
            with signals(prefix), warnings.catch_warnings():
                warnings.simplefilter("ignore")
                try:
                    return int(args._run(args) or 0)
                finally:
                    end_children()
        except Exception as exc:
            # a signal that lands inside C code becomes that code's error, the
            # interrupt as its cause (ImportError "initialization failed" when
            # it lands in an extension module's import): it is the interrupt
            cause = _interrupt_of(exc, Interrupted)
            if cause is not None and cause is not exc:
                raise cause from None
            raise
    except CommandFailed as exc:   # a cluster lost, files that could not be written
        sys.stderr.write(f"{prefix}: error: {one_line(exc)}\n")
        return 1
    except SpacearmError as exc:
        sys.stderr.write(f"{prefix}: error: {one_line(exc)}\n")
        return 2
    except Interrupted as exc:
        sys.stderr.write(f"{prefix}: interrupted ({exc})\n")
        return 128 + int(exc.signum)
    except KeyboardInterrupt:
        sys.stderr.write(f"{prefix}: interrupted (SIGINT)\n")
        return 130
    except RecursionError:
        sys.stderr.write(f"{prefix}: error: input nested too deeply\n")
        return 2
    except MemoryError:
        sys.stderr.write(f"{prefix}: error: out of memory; see the limits in "
                         f"'spacearm {args.command} --help'\n")
        return 2
    except OSError as exc:
        name = getattr(exc, "filename", None)
        if is_full(exc):   # a write outside a stage (a campaign's chunk): exit 1
            where = f" writing {name}" if name else ""
            sys.stderr.write(f"{prefix}: error: {full_cause(exc)}{where}\n")
            return 1
        what = getattr(exc, "strerror", None) or exc
        where = f"{name}: " if name else ""
        sys.stderr.write(f"{prefix}: error: {one_line(f'{where}{what}')}\n")
        return 2
    except _INPUT_ERRORS as exc:
        name = getattr(exc, "filename", None)
        what = getattr(exc, "strerror", None) or exc
        where = f"{name}: " if name else ""
        sys.stderr.write(f"{prefix}: error: {one_line(f'{where}{what}')}\n")
        return 2


def console() -> int:
    """The ``spacearm`` command (the console script): :func:`main`, then
    everything still alive is moved out of the garbage collector's reach
    (``gc.freeze``).  The interpreter's exit still runs every ``atexit``
    handler and closes every file, but its collections no longer traverse
    the millions of objects the libraries left (numba, matplotlib, SciPy):
    about 0.3 s of every command's exit.  Not in :func:`main`, which tests
    and scripts call in a process that goes on."""
    code = main()
    gc.freeze()
    return code


if __name__ == "__main__":
    raise SystemExit(console())
