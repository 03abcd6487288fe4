"""A watchdog for compiled code that ignores Ctrl-C (a user's kernel stuck in a loop).

Python handles a signal only between bytecodes, on the main thread: while the main thread is
inside a numba kernel that never returns, Ctrl-C, SIGTERM and SIGHUP are noted and never acted
on (and where the kernel holds the GIL, no Python thread runs either; the block of ticks
releases it for the thread that samples the next reference and logs the last block). `arm`
therefore installs a C-level handler for those signals, a few lines of LLVM IR compiled with
llvmlite (numba's backend; about 0.1 s).
It passes each signal on to Python (``PyErr_SetInterruptEx``: the run stops as an
interrupted run when the kernel returns) and starts an alarm of `GRACE_S` seconds, which the
Python-level handlers `disarm` as soon as they run. If the alarm fires, the compiled code did
not return: the handler writes one line to stderr and exits with status 130 at once. The run's
log stream, appended block by block, stays readable in the run's temporary directory
(``RunLog.load`` reads it).
"""

from __future__ import annotations

import ctypes
import signal
import sys
from typing import Any

#: Seconds compiled code has to return after a signal before the process exits.
GRACE_S = 3
#: Exit status of a run the watchdog ends (as Ctrl-C's).
EXIT_INTERRUPTED = 130

MESSAGE = (
    f"delta-arc: interrupted: compiled code did not return within {GRACE_S} s (a kernel stuck "
    "in a loop?); exiting; the log streamed so far is in the run's temporary directory beside "
    "--out (.NAME.tmp-*; RunLog.load reads it)\n"
).encode()

_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
_state: dict[str, Any] = {}  # the compiled handlers (kept alive), once armed


def _ir() -> str:
    n = len(MESSAGE)
    text = "".join(f"\\{b:02X}" for b in MESSAGE)
    return f"""
declare i32 @PyErr_SetInterruptEx(i32)
declare i32 @alarm(i32)
declare i64 @write(i32, ptr, i64)
declare void @_exit(i32)
@message = private constant [{n} x i8] c"{text}"
define void @on_signal(i32 %s) {{
  %r = call i32 @PyErr_SetInterruptEx(i32 %s)
  %a = call i32 @alarm(i32 {GRACE_S})
  ret void
}}
define void @on_alarm(i32 %s) {{
  %w = call i64 @write(i32 2, ptr @message, i64 {n})
  call void @_exit(i32 {EXIT_INTERRUPTED})
  unreachable
}}
"""


def _compile(libc: ctypes.CDLL) -> tuple[int, int]:
    import llvmlite.binding as llvm

    llvm.initialize_native_target()
    llvm.initialize_native_asmprinter()
    functions = {
        "alarm": libc.alarm,
        "write": libc.write,
        "_exit": libc._exit,
        "PyErr_SetInterruptEx": ctypes.pythonapi.PyErr_SetInterruptEx,
    }
    for name, fn in functions.items():
        llvm.add_symbol(name, ctypes.cast(fn, ctypes.c_void_p).value)
    module = llvm.parse_assembly(_ir())
    module.verify()
    machine = llvm.Target.from_default_triple().create_target_machine()
    engine = llvm.create_mcjit_compiler(module, machine)
    engine.finalize_object()
    _state["engine"] = engine  # the machine code lives as long as the engine
    return engine.get_function_address("on_signal"), engine.get_function_address("on_alarm")


def arm() -> bool:
    """Installs the watchdog under the current Python handlers (main thread, Linux or macOS).

    Signals with no Python handler (ignored, or the default action) are left as they are.

    Returns:
        Whether it is installed.
    """
    import threading

    if "engine" in _state:
        return True
    if sys.platform not in ("linux", "darwin"):
        return False
    if threading.current_thread() is not threading.main_thread():
        return False
    libc = ctypes.CDLL(None)
    try:
        on_signal, on_alarm = _compile(libc)
    except Exception:  # no llvmlite, or it refuses the IR: run without the watchdog
        return False
    install = libc.signal
    install.argtypes = [ctypes.c_int, ctypes.c_void_p]
    install.restype = ctypes.c_void_p
    for signum in _SIGNALS:
        if callable(signal.getsignal(signum)):
            install(signum, on_signal)
    install(signal.SIGALRM, on_alarm)
    return True


def disarm() -> None:
    """Cancels a pending alarm: Python runs again (the Python-level handlers call this)."""
    if "engine" in _state:
        ctypes.CDLL(None).alarm(0)
