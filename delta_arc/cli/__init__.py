"""Command line interface: ``delta-arc <subcommand>``; heavy work lives in the library.

One module per subcommand (``add_parser(sub)`` and the function it runs); the options that
several subcommands share are defined once in `delta_arc.cli.options`.
"""

from __future__ import annotations

import argparse
import errno
import os
import signal
import sys
import threading
from collections.abc import Sequence
from typing import Any

# MuJoCo picks its GL backend when first imported: headless EGL unless the user chose one.
os.environ.setdefault("MUJOCO_GL", "egl")
# Rerun's Rust logger would print its own multi-line errors (a full disk) beside our one line.
os.environ.setdefault("RUST_LOG", "off")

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
from delta_arc.cli.simulate import EXIT_DIVERGED, KeptRunBrokenPipe  # noqa: E402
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
    ``DELTA_ARC_DEBUG=1`` adds its traceback), 130 for Ctrl-C, 143 for SIGTERM and 129 for SIGHUP
    (handled like Ctrl-C), 141 for a closed output pipe.
    """
    _reopen_closed_streams()
    parser = get_argument_parser()
    args = parser.parse_args(argv)
    prefix = f"delta-arc {args.command}"
    bad_gl = _bad_mujoco_gl()
    if bad_gl:
        return _fail(prefix, bad_gl, 2)
    previous = _interrupt_on_termination()
    try:
        status = int(args.func(args) or 0)
        sys.stdout.flush()  # a closed pipe shows here, not at interpreter exit
        if status == 130 and _SIGNALLED:  # an interrupted run, stopped by SIGTERM or SIGHUP
            return 128 + _SIGNALLED[-1]
        return status
    except DeltaArcError as exc:
        return _fail(prefix, in_flags(exc), 2)
    except KeyboardInterrupt:
        if _SIGNALLED:
            name = signal.Signals(_SIGNALLED[-1]).name
            return _fail(prefix, f"interrupted ({name})", 128 + _SIGNALLED[-1], label="")
        return _fail(prefix, "interrupted", 130, label="")
    except BrokenPipeError as exc:
        _silence_stdout()
        kept = "; what was logged is written" if isinstance(exc, KeptRunBrokenPipe) else ""
        return _fail(prefix, f"output closed early (broken pipe){kept}", EXIT_BROKEN_PIPE)
    except MemoryError:
        return _fail(
            prefix,
            "out of memory; shorten run.duration or set run.log_rate_hz (e.g. 100)",
            1,
        )
    except OSError as exc:
        where = f": {exc.filename}" if exc.filename else ""
        if exc.errno in (errno.ENOSPC, errno.EDQUOT, errno.EFBIG):
            hint = "the disk is full (or a quota / ulimit -f); free space or write elsewhere"
        else:
            hint = "check the path and its mode"
        return _fail(prefix, f"{exc.strerror or exc}{where}; {hint}", 1)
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
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)


#: The termination signals received (SIGTERM, SIGHUP), handled like Ctrl-C.
_SIGNALLED: list[int] = []

#: What MuJoCo's ``MUJOCO_GL`` accepts on Linux (``mujoco.rendering.classic.gl_context``).
MUJOCO_GL_VALUES = (
    "egl", "osmesa", "glfw", "glx", "", "enable", "enabled", "on", "true", "1",
    "disable", "disabled", "off", "false", "0",
)  # fmt: skip


def _bad_mujoco_gl() -> str | None:
    """Why ``MUJOCO_GL`` is unusable (checked before MuJoCo reads it at import), or None."""
    value = os.environ.get("MUJOCO_GL", "")
    if value.lower().strip() in MUJOCO_GL_VALUES or sys.platform != "linux":
        return None
    return (
        f"MUJOCO_GL={value!r} is not a MuJoCo GL backend; set it to egl (headless, the default), "
        "osmesa or glfw (a display), or unset it"
    )


def _interrupt_on_termination() -> dict[int, Any]:
    """SIGTERM and SIGHUP stop a command as Ctrl-C does (outputs written, temp dirs handled).

    Returns:
        The previous handlers, to put back.
    """
    from delta_arc import _watchdog

    def interrupt(signum: int, frame: object) -> None:
        _watchdog.disarm()  # Python runs: the compiled code returned in time
        if signum != signal.SIGINT:
            _SIGNALLED.append(signum)
        raise KeyboardInterrupt

    previous: dict[int, Any] = {}
    if threading.current_thread() is not threading.main_thread():
        return previous
    if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        previous[signal.SIGINT] = signal.signal(signal.SIGINT, interrupt)
    for signum in (signal.SIGTERM, signal.SIGHUP):
        if signal.getsignal(signum) in (signal.SIG_DFL, None):
            previous[signum] = signal.signal(signum, interrupt)
    return previous


def _reopen_closed_streams() -> None:
    """A stdout or stderr closed by the caller (``>&-``) becomes /dev/null, not a crash.

    Python sets ``sys.stdout`` (``sys.stderr``) to None when its descriptor is closed at start;
    the command then runs, its files are written, and what it would print is dropped.
    """
    for name, fd in (("stdout", 1), ("stderr", 2)):
        if getattr(sys, name) is None:
            try:
                stream = open(os.devnull, "w")  # lives as long as the process
            except OSError:
                continue
            if stream.fileno() != fd:
                try:
                    os.dup2(stream.fileno(), fd)
                except OSError:
                    pass
            setattr(sys, name, stream)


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
