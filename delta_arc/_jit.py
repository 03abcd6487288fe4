"""Compiled kernels: ``kernel``, a disk cache that notices edits, and `compose` for composed ones.

Every compiled function of delta_arc is declared with `kernel` (numba ``njit`` with
``cache=True``) in the module of the Python class it speeds up. numba keys a cached function on
its own file only: a caller in one file that inlines a callee from another would keep loading a
stale machine code after the callee's file changed. This module registers a cache locator for
the package's functions whose source stamp is a digest of *every* Python file of the package,
plus the files of the compiled functions a kernel calls. Any edit therefore recompiles what
depends on it (tests/test_jit.py edits a copy of a kernel and checks the change is picked up).

A kernel composed at run time (the runner's block of ticks over the controller's ``step`` and
the nominal model's ``terms``, built-in or the user's) is a closure over other kernels, and numba
cannot cache a closure across processes: it keys the cache on the pickled closure cells, and a
pickled dispatcher carries a fresh id in every process, so each process compiled it again and
added one more cache file. `compose` turns such a closure into a small generated module, named
by a digest of what it composes, whose globals are the closure's kernels: numba's own cache then
loads it in every later process (see `compose`).

Cache files go to ``__pycache__`` beside the source when it is writable, else to the per-user
directory ``$XDG_CACHE_HOME/delta_arc/numba`` or ``~/.cache/delta_arc/numba`` (mode 0700,
`delta_arc._cache`); never to a shared temporary directory: without either, the run is refused
in one line. Composed modules and their cache files go to ``composed/`` in the per-user
directory (or in ``$NUMBA_CACHE_DIR``).
"""

from __future__ import annotations

import functools
import hashlib
import inspect
import os
import re
import sys
import textwrap
import time
from collections.abc import Callable
from pathlib import Path
from types import CodeType, ModuleType
from typing import Any

from numba import cfunc as numba_cfunc
from numba import njit
from numba.core import caching, config
from numba.core.registry import CPUDispatcher

from delta_arc._cache import user_cache_base, user_cache_dir

PACKAGE_DIR = Path(__file__).resolve().parent

#: The most composed kernels kept on disk; the least recently used beyond it are pruned.
MAX_COMPOSED = 32
#: A composed kernel used this recently is never pruned (another process may be running it) [s].
PRUNE_GRACE_S = 3600.0


@functools.cache
def _file_digest(path: str, mtime_ns: int, size: int) -> bytes:
    with open(path, "rb") as f:
        return hashlib.sha256(f.read()).digest()


def _digest_of(paths: list[Path]) -> str:
    h = hashlib.sha256()
    for path in sorted(set(paths)):
        try:
            st = path.stat()
        except OSError:
            continue
        h.update(str(path).encode())
        h.update(_file_digest(str(path), st.st_mtime_ns, st.st_size))
    return h.hexdigest()


_BLOCKS = (b"if", b"try", b"else", b"elif", b"except", b"finally", b"with")


def _module_imports(text: bytes) -> list[tuple[str, list[str]]]:
    """``(module, names)`` of the import statements run at a module's import (not in a function).

    A line scan, not a parse (a parse of the package costs a few tenths of a second): an import
    counts at the top level or in a top-level ``if`` / ``try`` / ``with`` block, except
    ``if TYPE_CHECKING:``.
    """
    found: list[tuple[str, list[str]]] = []
    lines = text.splitlines()
    top = b""
    i = 0
    while i < len(lines):
        line = lines[i]
        i += 1
        stripped = line.strip()
        if not stripped or stripped.startswith(b"#"):
            continue
        if not line[:1].isspace():
            top = stripped.split(b" ", 1)[0].rstrip(b":")
            if stripped.startswith(b"if TYPE_CHECKING"):  # for type checkers only: never runs
                top = b""
        elif top not in _BLOCKS:
            continue
        words = stripped.split(b"#", 1)[0].split()
        if len(words) >= 4 and words[0] == b"from" and words[2] == b"import":
            rest = b" ".join(words[3:])
            if rest.startswith(b"(") and b")" not in rest:
                while i < len(lines) and b")" not in rest:
                    rest += b" " + lines[i].split(b"#", 1)[0]
                    i += 1
            names = re.findall(rb"\w+", rest.replace(b" as ", b" "))
            found.append((words[1].decode(), [n.decode() for n in names]))
        elif len(words) >= 2 and words[0] == b"import":
            for name in b" ".join(words[1:]).split(b","):
                found.append((name.split()[0].decode(), []))
    return found


@functools.cache
def _imported_files(path: Path, mtime_ns: int, size: int) -> tuple[Path, ...]:
    """The package's files a package file imports, with the ``__init__`` of their packages."""
    found: list[Path] = []

    def add(module: str) -> None:
        parts = module.split(".")
        if parts[0] != PACKAGE_DIR.name:
            return
        for depth in range(1, len(parts)):  # the packages it passes through
            found.append(PACKAGE_DIR.joinpath(*parts[1:depth], "__init__.py"))
        base = PACKAGE_DIR.joinpath(*parts[1:])
        found.extend((base.with_suffix(".py"), base / "__init__.py"))

    for module, names in _module_imports(path.read_bytes()):
        if module.startswith("."):  # relative: from the file's own package
            level = len(module) - len(module.lstrip("."))
            anchor = path.parent.relative_to(PACKAGE_DIR.parent).parts
            module = ".".join([*anchor[: len(anchor) - level + 1], module.lstrip(".")])
        module = module.rstrip(".")
        add(module)
        for name in names:  # a name may be a submodule (``from delta_arc.robot import mjcf``)
            add(f"{module}.{name}")
    return tuple(dict.fromkeys(f for f in found if f.is_file()))


def package_dependencies(paths: list[Path]) -> list[Path]:
    """The package's files these files depend on: themselves and what they import, recursively.

    A compiled function's machine code depends only on values its module can see: its own and
    those it imports (whose modules may import them from further ones). So a package kernel's
    cache depends on its module's import closure, not on the whole package: an edit of the
    runner, the command line or the figures recompiles no kernel.
    """
    seen: set[Path] = set()
    stack = [p for p in paths if _in_package(p)]
    while stack:
        path = stack.pop()
        if path in seen:
            continue
        seen.add(path)
        try:
            st = path.stat()
        except OSError:
            continue
        stack += _imported_files(path, st.st_mtime_ns, st.st_size)
    return sorted(seen)


def _referenced_names(code: CodeType) -> set[str]:
    names = set(code.co_names)
    for const in code.co_consts:
        if isinstance(const, CodeType):
            names |= _referenced_names(const)
    return names


def _kernel_files(py_func: Any) -> list[Path]:
    """Source files of a function and of the compiled functions it calls (recursively).

    Followed through the closure cells and the globals the code names; a function without a
    source file (typed at a prompt) contributes its placeholder name, which `compose` refuses.
    """
    files: list[Path] = []
    seen: set[int] = set()
    stack = [py_func]
    while stack:
        fn = stack.pop()
        if id(fn) in seen:
            continue
        seen.add(id(fn))
        files.append(Path(fn.__code__.co_filename).resolve())
        values = []
        for cell in getattr(fn, "__closure__", None) or ():
            try:
                values.append(cell.cell_contents)
            except ValueError:  # an empty cell
                continue
        scope = getattr(fn, "__globals__", {})
        values += [scope[name] for name in _referenced_names(fn.__code__) if name in scope]
        stack += [value.py_func for value in values if isinstance(value, CPUDispatcher)]
    return files


def _in_package(py_file: str | Path) -> bool:
    try:
        Path(py_file).resolve().relative_to(PACKAGE_DIR)
    except ValueError:
        return False
    return True


class _PackageStampMixin:
    """Source stamp = digest of the files the kernel's module imports, and the called kernels'."""

    _py_func: Any

    def get_source_stamp(self) -> str:
        return _stamp(self._py_func)


def _stamp(py_func: Any) -> str:
    files = _kernel_files(py_func)
    return _digest_of(files + package_dependencies(files))


class _InTreeLocator(_PackageStampMixin, caching.InTreeCacheLocator):
    def __init__(self, py_func: Any, py_file: str) -> None:
        super().__init__(py_func, py_file)
        self._py_func = py_func

    @classmethod
    def from_function(cls, py_func: Any, py_file: str):  # type: ignore[override]
        user_dir = getattr(config, "CACHE_DIR", None)  # NUMBA_CACHE_DIR: the user's choice
        if user_dir or not _in_package(py_file):
            return None
        return super().from_function(py_func, py_file)


def _user_cache_root() -> Path:
    """The per-user kernel cache (`delta_arc._cache`: mode 0700, no shared fallback)."""
    return user_cache_base() / "delta_arc" / "numba"


class _UserWideLocator(_PackageStampMixin, caching.UserProvidedCacheLocator):
    def __init__(self, py_func: Any, py_file: str) -> None:
        self._py_file = py_file
        self._py_func = py_func
        self._lineno = py_func.__code__.co_firstlineno
        self._cache_path = str(self.root() / self.get_suitable_cache_subpath(py_file))

    @classmethod
    def root(cls) -> Path:
        custom = getattr(config, "CACHE_DIR", None)
        return Path(custom) if custom else _user_cache_root()

    @classmethod
    def from_function(cls, py_func: Any, py_file: str):  # type: ignore[override]
        if not _in_package(py_file):
            return None
        if not getattr(config, "CACHE_DIR", None):
            user_cache_dir("numba")  # private (0700) or refused in one line: no shared fallback
        self = cls(py_func, py_file)
        self.ensure_cache_path()
        return self


def composed_dir() -> Path:
    """Where `compose` writes its modules, each with its cache files beside it."""
    return _UserWideLocator.root() / "composed"


class _ComposedLocator(caching.InTreeCacheLocator):
    """A composed module's cache files lie beside it (so pruning one removes all of it).

    Its source stamp is numba's own, the module's content: the module is named by the digest
    of everything it depends on, so a changed dependency is a different module.
    """

    def __init__(self, py_func: Any, py_file: str) -> None:
        super().__init__(py_func, py_file)
        self._cache_path = os.path.dirname(py_file)

    @classmethod
    def from_function(cls, py_func: Any, py_file: str):  # type: ignore[override]
        if Path(py_file).resolve().parent != composed_dir().resolve():
            return None
        return super().from_function(py_func, py_file)


#: The mangled names of a composed module's functions begin so (``composed_`` and 24 hex digits).
_COMPOSED_SYMBOL = re.compile(r"(cfunc\.|_ZN7cpython)?_ZN33composed_[0-9a-f]{24}")


def _is_composed(library: Any) -> bool:
    """Whether a numba library defines a composed kernel (`compose`) in its LLVM module."""
    module = getattr(library, "_final_module", None)
    functions = getattr(module, "functions", ())
    return any(_COMPOSED_SYMBOL.match(fn.name) for fn in functions if not fn.is_declaration)


def _optimise_once(library: Any) -> bool:
    """The first of numba's two final module passes only; False where this numba has no such."""
    try:
        codegen = library._codegen
        passes, builder = codegen._module_pass_manager(
            loop_vectorize=codegen._loopvect,
            slp_vectorize=False,
            opt=codegen._opt_level,
            cost="cheap",
        )
        timings = library._recorded_timings
        module = library._final_module
        from numba.core.codegen import remove_redundant_nrt_refct
    except (AttributeError, ImportError):  # another numba than 0.6x: its own two passes
        return False
    with timings.record("Module passes (composed kernel: one pass)", builder):
        passes.run(module, builder)
    if not getattr(config, "LLVM_REFPRUNE_PASS", True):
        library._final_module = remove_redundant_nrt_refct(module)
    return True


def _composed_optimised_once(original: Callable[[Any], None]) -> Callable[[Any], None]:
    """The final optimisation of a numba library, with one pass instead of two for a composed one.

    numba links the optimised code of every callee into the caller's module and then optimises
    the whole module again at -O3, twice: a pass that inlines, then the full suite once more. A
    composed kernel is a loop over a controller's, a model's and a plant's kernels, each of them
    optimised in its own library already; there the second pass took about 3 s of a 4 s compile
    (the Delta's paper loop), and the first pass, -O3 itself, leaves it nothing measurable: the
    block's speed is the same and its results bit for bit the same (bench_sim.py,
    tests/sim/test_paper_unchanged.py). Every other kernel keeps numba's two passes.
    """

    @functools.wraps(original)
    def optimise(library: Any) -> None:
        if not (_is_composed(library) and _optimise_once(library)):
            original(library)

    optimise.__delta_arc__ = True  # type: ignore[attr-defined]
    return optimise


def _install() -> None:
    classes = caching.CacheImpl._locator_classes  # numba's ordered list of locators
    for cls in (_UserWideLocator, _InTreeLocator, _ComposedLocator):
        if cls not in classes:
            classes.insert(0, cls)
    from numba.core.codegen import CPUCodeLibrary

    final = CPUCodeLibrary._optimize_final_module
    if not getattr(final, "__delta_arc__", False):
        CPUCodeLibrary._optimize_final_module = _composed_optimised_once(final)  # type: ignore[method-assign]


_install()

#: The decorator of every compiled function of the package: ``@kernel`` or
#: ``@kernel(inline="always")``.
kernel: Callable[..., Any] = functools.partial(njit, cache=True)  # typed loosely: numba's stubs
# type a decorated function as a dispatcher that takes no arguments


def compose(fn: Any, cfunc: str | None = None, nogil: bool = False) -> Any:
    """Compiles a closure over kernels as one kernel, cached on disk across processes.

    ``fn`` is a plain (undecorated) nested function whose free variables are compiled functions
    (a controller's ``step``, a nominal model's ``terms``: the package's or a user's) or plain
    constants. Its source is written once into a module of `composed_dir`, named by a digest of
    the source, the bound names, each bound kernel's module and name, and the files the machine
    code depends on (the package's, every file of a user's kernel and the kernels it calls);
    the module's globals are the closure's globals plus the bound kernels, handed in when it is
    loaded, so nothing is imported by name (a user's file loaded by path works as well). The
    first process compiles it; every later one loads it from numba's cache. An edit of a user's
    file makes another digest: only the compositions over that file compile again. The
    `MAX_COMPOSED` most recently used compositions are kept, older ones pruned.

    A closure that cannot be cached (a kernel typed at a prompt, with no source file; a bound
    value that is not a kernel or a constant; no writable cache directory) is compiled in the
    process with plain ``njit``, as before.

    Args:
        fn: The closure.
        cfunc: A C signature (``"void(voidptr, voidptr)"``): compile ``fn`` as a numba
            ``cfunc`` of it (a C callback, MuJoCo's control callback) instead of a kernel.
        nogil: Release the GIL while the kernel runs (numba's ``nogil``), so other Python
            threads run meanwhile (the runner samples the next block's reference so).

    Returns:
        The composed kernel (a numba dispatcher, or a ``cfunc`` object).
    """
    cells = [cell.cell_contents for cell in fn.__closure__ or ()]
    bound = dict(zip(fn.__code__.co_freevars, cells, strict=True))
    digest = _composition_digest(fn, bound, cfunc, nogil)
    if digest is None:
        return _compiled_here(fn, cfunc, nogil)
    name = f"composed_{digest[:24]}"
    directory = composed_dir()
    path = directory / f"{name}.py"
    if not getattr(config, "CACHE_DIR", None):
        user_cache_dir("numba")  # private (0700) or refused in one line: no shared fallback
    try:
        directory.mkdir(parents=True, exist_ok=True)
        if not path.exists():
            _write_atomically(path, _composed_source(fn, bound, cfunc, nogil))
        os.utime(path)  # its last use, for pruning (numba's stamp is the content, not the time)
    except OSError:
        return _compiled_here(fn, cfunc, nogil)
    namespace = {k: v for k, v in fn.__globals__.items() if not k.startswith("__")}
    module = _load_module(name, path, {**namespace, **bound})
    _prune(directory, keep=path)
    return getattr(module, fn.__name__)


def _compiled_here(fn: Any, cfunc: str | None, nogil: bool = False) -> Any:
    """``fn`` compiled in this process only (a composition that cannot be cached)."""
    return njit(nogil=nogil)(fn) if cfunc is None else numba_cfunc(cfunc)(fn)


def _composition_digest(
    fn: Any, bound: dict[str, Any], cfunc: str | None = None, nogil: bool = False
) -> str | None:
    """The digest that names a composition, or None if it cannot be cached."""
    try:
        h = hashlib.sha256(textwrap.dedent(inspect.getsource(fn)).encode())
    except (OSError, TypeError):  # no source file
        return None
    if cfunc is not None:
        h.update(f"cfunc={cfunc};".encode())
    if nogil:
        h.update(b"nogil;")
    files = _kernel_files(fn)
    for key, value in sorted(bound.items()):
        if isinstance(value, CPUDispatcher):
            py_func = value.py_func
            h.update(f"{key}={py_func.__module__}:{py_func.__qualname__};".encode())
            files += _kernel_files(py_func)
        elif value is None or isinstance(value, bool | int | float | str):
            h.update(f"{key}={value!r};".encode())
        else:
            return None
    if not all(f.is_file() for f in files):
        return None
    h.update(_digest_of(files + package_dependencies(files)).encode())
    return h.hexdigest()


def _composed_source(
    fn: Any, bound: dict[str, Any], cfunc: str | None = None, nogil: bool = False
) -> str:
    source = textwrap.dedent(inspect.getsource(fn))
    if not source.startswith("def "):
        raise TypeError(f"compose takes an undecorated nested function, not {fn.__qualname__}")

    def origin(value: Any) -> str:
        if isinstance(value, CPUDispatcher):
            py_func = value.py_func
            return f"{py_func.__module__}.{py_func.__qualname__} ({py_func.__code__.co_filename})"
        return repr(value)

    lines = "".join(f"    {key} = {origin(value)}\n" for key, value in sorted(bound.items()))
    if cfunc is None:
        imports = "from delta_arc._jit import kernel as _kernel"
        decorator = "_kernel(nogil=True)" if nogil else "_kernel"
    else:
        imports, decorator = "from numba import cfunc as _cfunc", f"_cfunc({cfunc!r}, cache=True)"
    return (
        f'"""Generated by delta_arc._jit.compose: do not edit.\n\n'
        f"{fn.__module__}.{fn.__qualname__} with\n{lines}"
        f'"""\n\n{imports}\n\n\n'
        f"{source}\n\n{fn.__name__} = {decorator}({fn.__name__})\n"
    )


def _write_atomically(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)  # the same content whoever wins: numba's stamp is the content


def _load_module(name: str, path: Path, namespace: dict[str, Any]) -> ModuleType:
    """Runs the generated module with ``namespace`` as its globals (no bytecode file left)."""
    module = sys.modules.get(name)
    if module is not None and getattr(module, "__file__", None) == str(path):
        return module
    module = ModuleType(name)
    module.__dict__.update(namespace)
    module.__file__ = str(path)
    sys.modules[name] = module  # before it runs: a cfunc compiles (or loads) as it is defined,
    try:  # and numba finds the function's globals through its module's name
        exec(compile(path.read_text(), str(path), "exec"), module.__dict__)
    except BaseException:
        del sys.modules[name]
        raise
    return module


def _prune(directory: Path, keep: Path) -> None:
    """Removes compositions beyond the `MAX_COMPOSED` most recently used (with their caches)."""
    now = time.time()
    try:
        used = sorted(
            ((p.stat().st_mtime, p) for p in directory.glob("composed_*.py")), reverse=True
        )
    except OSError:
        return
    for mtime, path in used[MAX_COMPOSED:]:
        if path == keep or now - mtime < PRUNE_GRACE_S:
            continue
        for stale in directory.glob(f"{path.stem}.*"):  # the module, its cache, its marker
            stale.unlink(missing_ok=True)


#: `compile_elsewhere`: ``DELTA_ARC_PRECOMPILE=0`` never (a run compiles everything itself),
#: ``=1`` whenever it can help, however busy the machine; unset, where a core is idle.
PRECOMPILE_ENV = "DELTA_ARC_PRECOMPILE"


def compile_elsewhere(dispatcher: Any, sig: tuple) -> Any:
    """Starts compiling ``dispatcher`` for ``sig`` into the disk cache in a child process.

    The first run of a composition compiles every kernel it calls one after another, on one
    core. The costliest is often one kernel (the Delta's Pinocchio model: about half of a first
    run's compile): a child process compiles that one on another core while this process
    compiles the rest, then this process loads it from numba's cache instead of compiling it.
    The machine code is the same either way (the same source, compiler and CPU).

    Returns None, and nothing starts, where it cannot help: the kernel compiled in this process
    or on disk already, not one of the package's kernels (the child imports it by name), less
    than half a core idle now (one CPU; a parallel test suite), or `PRECOMPILE_ENV` says no.

    Returns:
        The child (a ``subprocess.Popen``; `wait_elsewhere` it), or None.
    """
    import subprocess

    py_func = getattr(dispatcher, "py_func", None)
    choice = os.environ.get(PRECOMPILE_ENV, "")
    if choice == "0" or py_func is None:
        return None
    if not py_func.__module__.startswith("delta_arc.") or "<" in py_func.__qualname__:
        return None
    if choice != "1" and _spare_cores() < 0.5:
        return None
    if sig in dispatcher.overloads or dispatcher._cache.load_overload(sig, dispatcher.targetctx):
        return None  # compiled already: nothing to gain
    import pickle

    child = subprocess.Popen(
        [sys.executable, "-c", "from delta_arc._jit import _compile_child; _compile_child()"],
        stdin=subprocess.PIPE,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    assert child.stdin is not None
    with child.stdin:
        child.stdin.write(pickle.dumps((py_func.__module__, py_func.__qualname__, sig)))
    return child


def has_disk_cache(dispatcher: Any) -> bool:
    """Whether numba's disk cache holds an index for this kernel (of any version), by a stat."""
    try:
        return Path(dispatcher._cache._cache_file._index_path).exists()
    except AttributeError:  # not a cached dispatcher: nothing to load
        return False


def _spare_cores(window_s: float = 0.1) -> float:
    """Cores idle now (``/proc/stat`` over ``window_s``); the CPU count less one elsewhere."""
    cpus = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()

    def times() -> tuple[int, int]:
        with open("/proc/stat") as f:
            values = [int(v) for v in f.readline().split()[1:]]
        return values[3] + values[4], sum(values)  # idle + iowait, all

    try:
        idle0, all0 = times()
        time.sleep(window_s)
        idle1, all1 = times()
    except (OSError, ValueError, IndexError):
        return (cpus or 1) - 1.0
    return (cpus or 1) * (idle1 - idle0) / max(1, all1 - all0)


def wait_elsewhere(child: Any, stop: bool = False) -> None:
    """Waits for a `compile_elsewhere` child (``stop``: stops it first); stops it on Ctrl-C.

    Whatever the child did, the caller compiles next: it loads what the child cached and
    compiles what it did not (a child that failed costs nothing but the wait).
    """
    if child is None:
        return
    try:
        if stop:
            child.kill()
        child.wait()
    except BaseException:
        child.kill()
        child.wait()
        raise


def _compile_child() -> None:
    """The child of `compile_elsewhere`: reads (module, qualname, signature) on stdin.

    It exits with its parent (it polls whether it was re-parented): a killed run leaves no
    compiler behind.
    """
    import importlib
    import pickle
    import threading

    parent = os.getppid()

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(0.2)
        os._exit(1)

    threading.Thread(target=watch, daemon=True).start()
    module, qualname, sig = pickle.loads(sys.stdin.buffer.read())
    target: Any = importlib.import_module(module)
    for part in qualname.split("."):
        target = getattr(target, part)
    target.compile(sig)


def warm_marker(dispatcher: Any) -> Path:
    """A file whose existence says this kernel's current version was compiled on this machine.

    Keyed on the same digest as the cache, so an edit (or a new user kernel) makes the next run
    say that it compiles first.
    """
    py_func = dispatcher.py_func
    own = Path(py_func.__code__.co_filename)
    if own.parent == composed_dir():  # named by its digest already; pruned with it
        return own.with_suffix(".warm")
    stamp = _stamp(py_func)
    name = f"{py_func.__module__}.{py_func.__qualname__}-{stamp[:16]}"
    name = name.replace("<", "").replace(">", "")
    for root in (_user_cache_root(), PACKAGE_DIR / "__pycache__"):
        try:
            (root / "warm").mkdir(parents=True, exist_ok=True)
            return root / "warm" / name
        except OSError:
            continue
    return PACKAGE_DIR / "__pycache__" / name


def is_compiled(fn: Any) -> bool:
    """Whether ``fn`` is a numba-compiled function (a dispatcher) the compiled loop can call."""
    return isinstance(fn, CPUDispatcher)
