"""Command line: ``pacing simulate|solve|compare|demo|serve|batch|calibrate|profile|replay|review ...``.

A thin front end over the library layer (`pacing.run` and the modules it
calls): each command parses its flags (derived from the option dataclasses,
`pacing.cli.args`), calls the library, and formats what comes back.  Each
command lives in a module of its own with ``register(subparsers)``.

``main(argv)`` returns the exit status: 0 success, 1 a solve that failed,
2 bad input (one line on stderr; a traceback only with ``--debug``).
"""
from __future__ import annotations

import argparse
import contextlib
import importlib
import os
import sys
import warnings

from .. import __version__
from ..errors import PacingError, SolveError

#: The command modules (of this package), in the order ``--help`` lists them, and the commands each registers.
COMMANDS = {"solve": ("simulate", "solve", "compare"), "demo": ("demo",), "serve": ("serve",), "batch": ("batch",),
            "calibrate": ("calibrate",), "replay": ("replay",), "profile": ("profile",), "review": ("review",)}


class Parser(argparse.ArgumentParser):
    """argparse with the package's rule for bad input: one line on stderr, exit status 2."""

    def error(self, message: str):
        self.exit(2, f"pacing: error: {_one_line(message)} (see '{self.prog} --help')\n")


def get_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The parser of every command, or of `command` alone (its module only is imported: a command's start).

    A name that is no command gets the whole parser, whose error lists them all.
    """
    parser = Parser(prog="pacing", description="Optimal pacing of a cyclist over a known course.")
    parser.add_argument("--version", action="version", version=f"pacing {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    modules = [m for m, names in COMMANDS.items() if command in names] or list(COMMANDS)
    for module in modules:
        importlib.import_module(f".{module}", __name__).register(sub)
    return parser


def _one_line(text: str) -> str:
    """A message on one line (a file name may hold a newline)."""
    return " ".join(str(text).split("\n")).replace("\r", " ")


#: Numeric warnings held back during a command, at most (the rest are counted).
HELD_WARNINGS = 20


@contextlib.contextmanager
def held_runtime_warnings(show_on_error: bool = False):
    """Hold back numpy's RuntimeWarnings (overflow, invalid value) while a command runs.

    On success they are shown after the output; when the command fails they
    are dropped (unless `show_on_error`, for ``--debug``), so that the error
    line is the only line: the error says what was wrong, the warnings were
    only its symptoms.  Other warnings pass through as they come.
    """
    held: list = []
    more = 0
    show = warnings.showwarning

    def hold(message, category, filename, lineno, file=None, line=None):
        nonlocal more
        if not issubclass(category, RuntimeWarning):
            return show(message, category, filename, lineno, file, line)
        if len(held) < HELD_WARNINGS:
            held.append((message, category, filename, lineno))
        else:
            more += 1

    def replay():
        for message, category, filename, lineno in held:
            show(message, category, filename, lineno)
        if more:
            print(f"pacing: {more} more numeric warnings", file=sys.stderr)

    with warnings.catch_warnings():
        warnings.showwarning = hold
        try:
            yield
        except BaseException:
            if show_on_error:
                replay()
            raise
    replay()


#: BLAS threads of the solvers the CLI loads, unless the environment says otherwise.
BLAS_THREADS = "1"


def main(argv: list[str] | None = None) -> int:
    # IPOPT's linear algebra (MUMPS on CasADi's own OpenBLAS, loaded at the first solve, after this line) gains
    # nothing from BLAS threads on these banded programs, and they spin on the other cores: the same wall time
    # for up to twice the CPU (measured in the commit that set this), and that core belongs to the batch's and
    # the web's other solves.  OPENBLAS_NUM_THREADS set by the user wins (docs/cli.md).
    os.environ.setdefault("OPENBLAS_NUM_THREADS", BLAS_THREADS)
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = get_parser(argv[0] if argv else None)
    args = parser.parse_args(argv)
    debug = getattr(args, "debug", False)
    try:
        with held_runtime_warnings(show_on_error=debug):
            return int(args.func(args) or 0)
    except SolveError as exc:
        if debug:
            raise
        print(f"pacing: solve failed: {_one_line(exc)}", file=sys.stderr)
        return 1
    except PacingError as exc:
        if debug:
            raise
        print(f"pacing: error: {_one_line(exc)}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # the reader of our output went away (| head): nothing to say, nobody to say it to
        try:
            sys.stdout = open(os.devnull, "w")
        except OSError:
            pass
        return 0
    except OSError as exc:  # a path the user gave cannot be read or written: bad input, one line
        if debug:
            raise
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"pacing: error: {_one_line(where + str(exc.strerror or exc))}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("pacing: interrupted", file=sys.stderr)
        return 130
