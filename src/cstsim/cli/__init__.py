"""The ``cstsim`` command line.

Each command group lives in a module of its own (:mod:`.run`, :mod:`.duty`, :mod:`.htc`,
:mod:`.sweep`, :mod:`.params`, :mod:`.sensitivity`, :mod:`.optimise`, :mod:`.logs`,
:mod:`.fmu`, :mod:`.validate`, :mod:`.observe`) with an
``add_commands(sub, common)`` that adds its parsers; the modules import the model and
the analyses only when a command runs, so that ``cstsim --help`` starts quickly.
"""

from __future__ import annotations

import argparse
import sys

from .. import __version__
from ..errors import CstError
from . import duty, fmu, htc, logs, observe, optimise, params, run, sensitivity, sweep, validate

GROUPS = (run, duty, htc, sweep, params, sensitivity, optimise, logs, fmu, validate, observe)


class Parser(argparse.ArgumentParser):
    """argparse's parser, whose refusals are one ``error:`` line (and exit 2) naming the
    command and pointing to its help, not a usage block."""

    def error(self, message: str):
        print(f"error: {self.prog}: {message} (see '{self.prog} --help')", file=sys.stderr)
        raise SystemExit(2)


def build_parser() -> argparse.ArgumentParser:
    p = Parser(
        prog="cstsim",
        description="Simulator of Controlled Start Transmissions: planetary gearbox, wet "
        "clutch and separator disc temperature.",
    )
    p.add_argument("--debug", action="store_true", help="show tracebacks of errors")
    p.add_argument("--version", action="version", version=f"cstsim {__version__}")
    sub = p.add_subparsers(dest="command", required=True)
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument(
        "--debug", action="store_true", default=argparse.SUPPRESS, help="show tracebacks of errors"
    )
    for group in GROUPS:
        group.add_commands(sub, common)
    return p


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    from .. import core, files

    files.HELD_NOTES = []
    core.stop_on_interrupt()
    core.stop_on_terminate()
    try:
        rc = args.func(args)
        for note in files.HELD_NOTES:
            print(note, file=sys.stderr)
        return rc
    except CstError as exc:
        if args.debug:
            raise
        lines = getattr(exc, "problems", None) or str(exc).splitlines() or [type(exc).__name__]
        for line in lines:
            print(f"error: {line}", file=sys.stderr)
        return 2
    except BrokenPipeError:
        return 0
    except KeyboardInterrupt:
        core.clear_stop()
        if args.debug:
            raise
        if core.TERMINATED[0]:
            print("terminated", file=sys.stderr)
            return 143  # 128 + SIGTERM, as a shell reports a process it killed
        print("interrupted", file=sys.stderr)
        return 130
    except OSError as exc:  # a file or folder that cannot be read or written
        if args.debug:
            raise
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"error: {where}{exc.strerror or exc}", file=sys.stderr)
        return 2
    finally:
        files.HELD_NOTES = None


if __name__ == "__main__":
    sys.exit(main())


__all__ = ["main"]
