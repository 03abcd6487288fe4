"""Controllers by name: the built-ins, installed plugins, ``module:Class`` and ``file.py:Class``.

A scenario's ``controller.kind`` (and ``delta-arc simulate --controller``) names a controller:

- a built-in: ``"arc"``, ``"nominal"``, ``"pd"``;
- a plugin registered by an installed package under the entry-point group
  ``delta_arc.controllers`` (``[project.entry-points."delta_arc.controllers"]
  my_ctrl = "my_pkg.ctrl:MyController"`` in its pyproject.toml), by its entry-point name;
- ``"package.module:Class"`` (importable from ``sys.path``);
- ``"path/to/file.py:Class"`` (a file: in a scenario file, relative to that file; on the
  command line or in Python, relative to the working directory; or absolute).

Every worker of a sweep resolves the same name the same way, so user controllers run on the
serial, process and Dask executors alike.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import importlib
import importlib.util
import sys
from importlib import metadata
from pathlib import Path
from typing import TYPE_CHECKING, Any

from delta_arc.errors import ConfigError, UnknownNameError

if TYPE_CHECKING:
    from delta_arc.control.base import Controller

    #: The built-in controllers by name (loaded on first use: they load their kernels).
    BUILTIN_CONTROLLERS: dict[str, type[Controller]]


@functools.cache
def _builtin_controllers() -> dict[str, type[Controller]]:
    from delta_arc.control.arc import ARC
    from delta_arc.control.nominal import NominalControl
    from delta_arc.control.pd import PDGravity

    return {"arc": ARC, "nominal": NominalControl, "pd": PDGravity}


def __getattr__(name: str) -> Any:
    if name == "BUILTIN_CONTROLLERS":
        return _builtin_controllers()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


ENTRY_POINT_GROUP = "delta_arc.controllers"


def plugin_names() -> list[str]:
    """Names of the controllers installed packages register (entry points)."""
    return sorted(ep.name for ep in metadata.entry_points(group=ENTRY_POINT_GROUP))


def controller_class(kind: str) -> type[Controller]:
    """The controller class a ``controller.kind`` names (see the module docstring).

    Raises:
        UnknownNameError: For a plain name that is neither built in nor a plugin.
        ConfigError: For a module, file or class that cannot be loaded, or a class that does
            not implement the protocol.
    """
    if not isinstance(kind, str) or not kind:
        raise ConfigError("controller.kind", kind, "a controller name (e.g. 'arc')")
    builtins = _builtin_controllers()
    if kind in builtins:
        return builtins[kind]
    if ":" not in kind:
        eps = {ep.name: ep for ep in metadata.entry_points(group=ENTRY_POINT_GROUP)}
        if kind not in eps:
            valid = [*builtins, *sorted(eps), "package.module:Class", "file.py:Class"]
            raise UnknownNameError("controller", kind, valid)
        try:
            cls = eps[kind].load()
        except Exception as exc:  # a plugin's own import error, whatever it is
            raise ConfigError(
                "controller.kind", kind, f"an importable plugin ({type(exc).__name__}: {exc})"
            ) from None
        return _checked(kind, cls)
    where, _, name = kind.rpartition(":")
    module = _load_file(kind, where) if split_file_kind(kind) else _load_module(kind, where)
    cls = getattr(module, name, None)
    if cls is None:
        raise ConfigError("controller.kind", kind, f"a class named {name!r} in {where}")
    return _checked(kind, cls)


def split_file_kind(kind: str) -> tuple[str, str] | None:
    """``"path/to/file.py:Class"`` -> ``("path/to/file.py", "Class")``; None for other kinds."""
    where, sep, name = kind.rpartition(":")
    return (where, name) if sep and where.endswith(".py") else None


def _load_module(kind: str, name: str):
    try:
        return importlib.import_module(name)
    except Exception as exc:  # ImportError, or whatever the module raises on import
        raise ConfigError(
            "controller.kind", kind, f"an importable module ({type(exc).__name__}: {exc})"
        ) from None


def _load_file(kind: str, where: str):
    path = Path(where).expanduser().resolve()
    if not path.is_file():
        raise ConfigError("controller.kind", kind, f"an existing Python file ({path} is not one)")
    # The file's own stem as the module name, as "import stem" beside it would give: numba's
    # disk cache of a kernel records its module's name and imports it again on loading.
    module_name = path.stem
    loaded = sys.modules.get(module_name)
    if loaded is not None and Path(getattr(loaded, "__file__", "") or "").resolve() == path:
        return loaded
    if loaded is not None or not module_name.isidentifier():  # the name is another module's
        digest = hashlib.sha256(str(path).encode()).hexdigest()[:12]
        module_name = f"delta_arc_user_{path.stem}_{digest}"
        if module_name in sys.modules:
            return sys.modules[module_name]
    spec = importlib.util.spec_from_file_location(module_name, path)
    if spec is None or spec.loader is None:
        raise ConfigError("controller.kind", kind, "a loadable Python file")
    module = importlib.util.module_from_spec(spec)
    sys.modules[module_name] = module
    try:
        spec.loader.exec_module(module)
    except Exception as exc:
        del sys.modules[module_name]
        raise ConfigError(
            "controller.kind", kind, f"a file that imports ({type(exc).__name__}: {exc})"
        ) from None
    return module


def _checked(kind: str, cls: object) -> type[Controller]:
    """The class if it implements the protocol, else a one-line error naming what is missing."""
    from delta_arc.control.base import Controller

    if not isinstance(cls, type) or not issubclass(cls, Controller):
        raise ConfigError(
            "controller.kind",
            kind,
            "a subclass of delta_arc.Controller (implement compute(observation, dt))",
        )
    if getattr(cls, "__abstractmethods__", None):
        missing = ", ".join(sorted(cls.__abstractmethods__))
        raise ConfigError("controller.kind", kind, f"a class that implements {missing}")
    params = getattr(cls, "Parameters", None)
    if not (isinstance(params, type) and dataclasses.is_dataclass(params)):
        raise ConfigError(
            "controller.kind", kind, "a class whose Parameters is a dataclass of its parameters"
        )
    no_default = [
        f.name
        for f in dataclasses.fields(params)
        if f.init and f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
    ]
    if no_default:
        raise ConfigError(
            "controller.kind",
            kind,
            "a Parameters dataclass whose fields all have defaults (the scenario sets them by "
            "name, over the defaults)",
            f"give {', '.join(no_default)} a default",
        )
    return cls
