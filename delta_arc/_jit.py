"""Compiled kernels: the ``kernel`` decorator and a disk cache that notices edits in any file.

Every compiled function of delta_arc is declared with `kernel` (numba ``njit`` with
``cache=True``) in the module of the Python class it speeds up. numba keys a cached function on
its own file only: a caller in one file that inlines a callee from another would keep loading a
stale machine code after the callee's file changed. This module registers a cache locator for
the package's functions whose source stamp is a digest of *every* Python file of the package,
plus the files of the compiled functions a composed kernel captures (the runner builds its
loop as a closure over the controller's and the nominal model's kernels, which may be the
user's). Any edit therefore recompiles what depends on it (tests/test_jit.py edits a copy of a
kernel and checks the change is picked up).

Cache files go to ``__pycache__`` beside the source when it is writable, else to the per-user
directory ``$XDG_CACHE_HOME/delta_arc/numba`` or ``~/.cache/delta_arc/numba`` (mode 0700,
`delta_arc._cache`); never to a shared temporary directory: without either, the run is refused
in one line.
"""

from __future__ import annotations

import functools
import hashlib
from collections.abc import Callable
from pathlib import Path
from typing import Any

from numba import njit
from numba.core import caching, config
from numba.core.registry import CPUDispatcher

from delta_arc._cache import user_cache_base, user_cache_dir

PACKAGE_DIR = Path(__file__).resolve().parent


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


def package_sources() -> list[Path]:
    """Every Python file of the package (what a package kernel's cache depends on)."""
    return sorted(PACKAGE_DIR.rglob("*.py"))


def _captured_files(py_func: Any) -> list[Path]:
    """Source files of the compiled functions a closure captures (recursively)."""
    files: list[Path] = []
    seen: set[int] = set()
    stack = [py_func]
    while stack:
        fn = stack.pop()
        if id(fn) in seen:
            continue
        seen.add(id(fn))
        for cell in getattr(fn, "__closure__", None) or ():
            try:
                value = cell.cell_contents
            except ValueError:  # an empty cell
                continue
            if isinstance(value, CPUDispatcher):
                files.append(Path(value.py_func.__code__.co_filename).resolve())
                stack.append(value.py_func)
    return files


def _in_package(py_file: str) -> bool:
    try:
        Path(py_file).resolve().relative_to(PACKAGE_DIR)
    except ValueError:
        return False
    return True


class _PackageStampMixin:
    """Source stamp = digest of the package's files and the captured kernels' files."""

    _py_func: Any

    def get_source_stamp(self) -> str:
        return _digest_of(package_sources() + _captured_files(self._py_func))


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


def _install() -> None:
    classes = caching.CacheImpl._locator_classes  # numba's ordered list of locators
    for cls in (_UserWideLocator, _InTreeLocator):
        if cls not in classes:
            classes.insert(0, cls)


_install()

#: The decorator of every compiled function of the package: ``@kernel`` or
#: ``@kernel(inline="always")``.
kernel: Callable[..., Any] = functools.partial(njit, cache=True)  # typed loosely: numba's stubs
# type a decorated function as a dispatcher that takes no arguments


def warm_marker(dispatcher: Any) -> Path:
    """A file whose existence says this kernel's current version was compiled on this machine.

    Keyed on the same digest as the cache, so an edit (or a new user kernel) makes the next run
    say that it compiles first.
    """
    stamp = _digest_of(package_sources() + _captured_files(dispatcher.py_func))
    name = f"{dispatcher.py_func.__qualname__}-{stamp[:16]}".replace("<", "").replace(">", "")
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
