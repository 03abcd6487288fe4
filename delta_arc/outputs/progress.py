"""Progress of a command, with one policy: live on a terminal, a few plain lines otherwise.

A `Progress` display follows a command through named phases (``simulate``, ``log``,
``figures``, ``recording``, ``video`` for ``delta-arc simulate``). On a terminal (stderr is a tty)
the current phase is one line rewritten in place (``[2/5] simulate  45%  18000/40000 ticks,
3 s left``) and each finished phase leaves one line with its time; elsewhere (a pipe, a log file,
CI) only the finished phases' lines are written, so a log reads as a few plain lines. ``quiet``
writes nothing. Notices (``compiling kernels ...``) are one line in both modes.

The runner reports through the callback protocol ``progress(phase, done, total)``: ``"compile"``
with ``(0, 1)`` before compiling kernels that are not cached yet and ``(1, 1)`` after, and
``"simulate"`` with ticks done and the total every few hundred ticks. A `Progress` is such a
callback. Compiling happens within the current phase: a notice before, a line with the measured
time after, and the phase's numbering (``[1/3]``) unchanged; the phase's own time leaves the
compile out.
"""

from __future__ import annotations

import contextlib
import sys
import time
from collections.abc import Iterator, Sequence
from typing import TextIO

#: What ``progress(phase, done, total)`` counts in each phase, for the live line.
UNITS = {"simulate": "ticks", "sweep": "points"}

COMPILE_NOTICE = "compiling the numba kernels (first run on this machine; cached afterwards)"


class Progress:
    """One progress display over the phases of a command (see the module docstring).

    Args:
        command: The command, e.g. ``"simulate"``; prefixes every line.
        phases: The phases expected, in order (numbers the live line: ``[2/5]``); a phase
            reported but not listed is added at the end.
        quiet: Write nothing.
        live: Rewrite a line in place; default: whether ``stream`` is a terminal.
        stream: Where to write (default: stderr).
    """

    def __init__(
        self,
        command: str,
        phases: Sequence[str] = (),
        *,
        quiet: bool = False,
        live: bool | None = None,
        stream: TextIO | None = None,
    ) -> None:
        self.command = command
        self.phases = list(phases)
        self.quiet = quiet
        self.stream = stream if stream is not None else sys.stderr
        self.live = (not quiet) and (_isatty(self.stream) if live is None else live)
        self.times: dict[str, float] = {}
        self._current: str | None = None
        self._t0 = 0.0
        self._last_draw = 0.0
        self._drawn = False
        self._noticed: set[str] = set()
        self._compile_t0: float | None = None

    # --- the callback protocol

    def __call__(self, phase: str, done: int, total: int) -> None:
        """Reports ``done`` of ``total`` in ``phase``; a new phase ends the current one."""
        if phase == "compile":  # within the current phase: its number and count stay
            if done < total:
                self.notice(COMPILE_NOTICE)
                self._compile_t0 = time.perf_counter()
            elif self._compile_t0 is not None:
                elapsed = time.perf_counter() - self._compile_t0
                self._compile_t0 = None
                self.times["compile"] = elapsed
                self._t0 += elapsed  # the phase's own time leaves the compile out
                self._line(f"delta-arc {self.command}: compiled the kernels in {elapsed:.1f} s")
            return
        if phase != self._current:
            self.start(phase)
        self._draw(done, total)
        if total and done >= total:
            self.finish(f"{total} {UNITS.get(phase, '')}".rstrip())

    # --- phases

    def start(self, phase: str) -> None:
        """Starts ``phase`` (ending the current one)."""
        if self._current is not None:
            self.finish()
        if phase not in self.phases:
            self.phases.append(phase)  # an unlisted phase goes last: the count only grows
        self._current = phase
        self._t0 = time.perf_counter()
        self._last_draw = 0.0
        self._draw(0, 0)

    def finish(self, detail: str = "") -> None:
        """Ends the current phase with one line: its name, time and ``detail``."""
        phase = self._current
        if phase is None:
            return
        self._current = None
        elapsed = time.perf_counter() - self._t0
        self.times[phase] = elapsed
        extra = f" ({detail})" if detail else ""
        self._line(f"{self._label(phase)} done in {elapsed:.1f} s{extra}")

    @contextlib.contextmanager
    def phase(self, phase: str) -> Iterator[None]:
        """Runs a block as ``phase``: started on entry, finished on a normal exit.

        On an error the phase is dropped without its line (the error is the one line to read);
        on Ctrl-C it is finished as ``interrupted``.
        """
        self.start(phase)
        try:
            yield
        except KeyboardInterrupt:
            if self._current == phase:
                self.finish("interrupted")
            raise
        except BaseException:
            if self._current == phase:
                self.abandon()
            raise
        if self._current == phase:
            self.finish()

    def abandon(self) -> None:
        """Drops the current phase without a line (clearing the live line)."""
        self._current = None
        if self.live and self._drawn:
            self._write("\r\x1b[2K")
            self._drawn = False

    def notice(self, text: str) -> None:
        """One line, once per text (e.g. before a first-run compile)."""
        if text in self._noticed:
            return
        self._noticed.add(text)
        self._line(text)

    def close(self) -> None:
        """Ends the current phase, if any."""
        if self._current is not None:
            self.finish()

    # --- output

    def _label(self, phase: str) -> str:
        k = self.phases.index(phase) + 1 if phase in self.phases else 0
        return f"delta-arc {self.command} [{k}/{len(self.phases)}] {phase}"

    def _draw(self, done: int, total: int) -> None:
        if not self.live or self._current is None:
            return
        now = time.perf_counter()
        if self._drawn and now - self._last_draw < 0.1 and done < total:
            return
        self._last_draw = now
        text = f"{self._label(self._current)} ..."
        if total:
            elapsed = now - self._t0
            left = elapsed * (total - done) / done if done else float("nan")
            unit = UNITS.get(self._current, "")
            text = f"{self._label(self._current)} {100 * done / total:3.0f}%  {done}/{total} {unit}"
            if done and left == left:
                text += f", {left:.0f} s left"
        self._write("\r\x1b[2K" + text)
        self._drawn = True

    def _line(self, text: str) -> None:
        if self.quiet:
            return
        prefix = "\r\x1b[2K" if self.live and self._drawn else ""
        self._drawn = False
        self._write(prefix + text + "\n")

    def _write(self, text: str) -> None:
        try:
            self.stream.write(text)
            self.stream.flush()
        except (BrokenPipeError, ValueError):  # a closed stderr must not end the run
            self.quiet = True


def _isatty(stream: TextIO) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):
        return False
