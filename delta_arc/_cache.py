"""The per-user cache directory: compiled kernels and generated models, private to the user.

``$XDG_CACHE_HOME/delta_arc/<kind>`` (an absolute ``XDG_CACHE_HOME`` only: the XDG base
directory spec says a relative one is ignored), else ``~/.cache/delta_arc/<kind>``. The
directories this creates have mode 0700, and one that exists must belong to the user and be
writable by nobody else: a cache in a shared place (the temporary directory) could be planted
with files the next run loads (numba's index files are pickles). Where no such directory can
be had, the run is refused in one line (`CacheError`), never moved to a shared fallback.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

from delta_arc.errors import CacheError

__all__ = ["CacheError", "user_cache_base", "user_cache_dir"]


def user_cache_base() -> Path:
    """``$XDG_CACHE_HOME`` if it is an absolute path, else ``~/.cache``."""
    xdg = os.environ.get("XDG_CACHE_HOME", "")
    if xdg and os.path.isabs(xdg):
        return Path(xdg)
    return Path(os.path.expanduser("~")) / ".cache"


def user_cache_dir(kind: str) -> Path:
    """The private cache directory ``<base>/delta_arc/<kind>``, created with mode 0700.

    Raises:
        CacheError: If it cannot be created, is not a directory, belongs to another user or
            is writable by others.
    """
    base = user_cache_base()
    target = base / "delta_arc" / kind
    hint = "set XDG_CACHE_HOME to an absolute directory of your own (e.g. ~/.cache)"
    try:
        base.mkdir(parents=True, exist_ok=True, mode=0o700)
        for directory in (base / "delta_arc", target):
            directory.mkdir(exist_ok=True, mode=0o700)
            _check_private(directory, hint)
        probe = target / f".probe-{os.getpid()}"
        probe.touch()
        probe.unlink()
    except OSError as exc:
        raise CacheError(
            f"cannot use the cache directory {target} ({exc.strerror or exc}); {hint}"
        ) from None
    return target


def _check_private(directory: Path, hint: str) -> None:
    info = os.lstat(directory)
    if not stat.S_ISDIR(info.st_mode):
        raise CacheError(f"the cache path {directory} is not a directory; {hint}")
    if hasattr(os, "getuid") and info.st_uid != os.getuid():
        raise CacheError(f"the cache directory {directory} belongs to another user; {hint}")
    if info.st_mode & (stat.S_IWGRP | stat.S_IWOTH):
        raise CacheError(
            f"the cache directory {directory} is writable by others (mode "
            f"{stat.S_IMODE(info.st_mode):o}); chmod 700 it, or {hint}"
        )
