"""Command line interface: ``delta-arc <subcommand>``; heavy work lives in the library.

One module per subcommand (``add_parser(sub)`` and the function it runs); the options that
several subcommands share are defined once in `delta_arc.cli.options`.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence

# MuJoCo picks its GL backend when first imported: headless EGL unless the user chose one.
os.environ.setdefault("MUJOCO_GL", "egl")

from delta_arc.cli import (  # noqa: E402
    check_model,
    compare,
    design,
    export,
    inspect,
    interact,
    render,
    reproduce,
    rerun,
    simulate,
    study,
    sweep,
    view,
)
from delta_arc.cli.options import in_flags, scenario_from_args  # noqa: E402
from delta_arc.cli.simulate import EXIT_DIVERGED  # noqa: E402
from delta_arc.errors import DeltaArcError  # noqa: E402

__all__ = ["EXIT_BROKEN_PIPE", "EXIT_DIVERGED", "get_argument_parser", "main", "scenario_from_args"]

#: The subcommands, in the order ``--help`` lists them.
COMMANDS = (
    simulate,
    sweep,
    reproduce,
    design,
    inspect,
    render,
    view,
    interact,
    study,
    check_model,
    compare,
    rerun,
    export,
)

#: Exit status of a command whose output pipe was closed (128 + SIGPIPE, as a shell reports it).
EXIT_BROKEN_PIPE = 141


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line (the usage is one ``--help`` away)."""

    def error(self, message: str) -> None:  # type: ignore[override]
        """Prints one line and exits with status 2."""
        self.exit(2, f"{self.prog}: error: {_one_line(message)} (see {self.prog} --help)\n")


def _one_line(text: object) -> str:
    """Collapses a message onto one line."""
    return " ".join(str(text).split()) or "(no message)"


def get_argument_parser() -> argparse.ArgumentParser:
    """Builds the ``delta-arc`` parser with one subparser per subcommand."""
    parser = _Parser(
        prog="delta-arc",
        description="Adaptive robust control of a Delta robot under fuzzy uncertainty.",
    )
    parser.add_argument(
        "--version",
        action=_VersionAction,
        help="print the package version, git commit and library versions, then exit",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for command in COMMANDS:
        command.add_parser(sub)
    return parser


class _VersionAction(argparse.Action):
    """``--version``: the provenance line(s), computed only when asked for."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, **kwargs) -> None:
        super().__init__(option_strings, dest=dest, nargs=0, default=argparse.SUPPRESS, **kwargs)

    def __call__(self, parser, namespace, values, option_string=None) -> None:
        from delta_arc.outputs.provenance import version_text

        print(version_text())
        parser.exit()


def main(argv: Sequence[str] | None = None) -> int:
    """Runs the command line; returns the process exit status.

    Every error a user can cause is one line on stderr and a non-zero status: 2 for the
    project's errors and refused input, 1 for a foreign error (filesystem, decoding, memory;
    ``DELTA_ARC_DEBUG=1`` adds its traceback), 130 for Ctrl-C, 141 for a closed output pipe.
    """
    parser = get_argument_parser()
    args = parser.parse_args(argv)
    prefix = f"delta-arc {args.command}"
    try:
        status = int(args.func(args) or 0)
        sys.stdout.flush()  # a closed pipe shows here, not at interpreter exit
        return status
    except DeltaArcError as exc:
        return _fail(prefix, in_flags(exc), 2)
    except KeyboardInterrupt:
        return _fail(prefix, "interrupted", 130, label="")
    except BrokenPipeError:
        _silence_stdout()
        return _fail(prefix, "output closed early (broken pipe)", EXIT_BROKEN_PIPE)
    except MemoryError:
        return _fail(
            prefix,
            "out of memory; shorten run.duration or set run.log_rate_hz (e.g. 100)",
            1,
        )
    except OSError as exc:
        where = f": {exc.filename}" if exc.filename else ""
        return _fail(prefix, f"{exc.strerror or exc}{where}; check the path and its mode", 1)
    except UnicodeError as exc:
        return _fail(prefix, f"a file is not UTF-8 text ({exc}); give a text file", 1)
    except Exception as exc:  # the last line of defence: one line, traceback on request
        if os.environ.get("DELTA_ARC_DEBUG"):
            raise
        return _fail(
            prefix,
            f"unexpected {type(exc).__name__}: {exc} (a bug: please report it; "
            "DELTA_ARC_DEBUG=1 shows the traceback)",
            1,
        )


def _fail(prefix: str, message: str, status: int, label: str = "error: ") -> int:
    try:
        print(f"{prefix}: {label}{_one_line(message)}", file=sys.stderr, flush=True)
    except (BrokenPipeError, ValueError):
        pass
    return status


def _silence_stdout() -> None:
    """Points stdout at /dev/null so that the interpreter's last flush cannot fail again."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass
