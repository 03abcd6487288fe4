"""A run's log, or a sweep's or comparison's table, as CSV or Parquet for other tools.

A run directory's log becomes one row per logged tick with units in the column names
(`delta_arc.sim.runlog.RunLog.columns`); a sweep directory (``results.csv``) or a comparison
directory (``comparison.csv``) gives its table. `read_table` opens either kind of table as a
pandas DataFrame, as ``RunLog.load(RUN_DIR).to_pandas()`` opens a log.
"""

from __future__ import annotations

import csv
import os
from pathlib import Path
from typing import Any

from delta_arc.errors import InputFileError, OutputError, UnknownNameError

FORMATS = ("csv", "parquet")
#: The table files a directory may hold, in the order they are looked for.
TABLES = ("comparison", "results")


def table_stem(directory: str | Path) -> str | None:
    """``"comparison"`` or ``"results"`` for a comparison or sweep directory, else None."""
    directory = Path(directory)
    for stem in TABLES:
        if (directory / f"{stem}.csv").is_file():
            return stem
    return None


def read_table(directory: str | Path) -> Any:
    """A sweep's or comparison's table as a pandas DataFrame (its Parquet file if there).

    Raises:
        InputFileError: If the directory holds no results.csv nor comparison.csv.
        DependencyError: Without pandas.
    """
    from delta_arc.errors import DependencyError

    directory = Path(directory)
    stem = table_stem(directory)
    if stem is None:
        raise InputFileError(
            directory,
            "holds no results.csv (a sweep) nor comparison.csv (a comparison)",
            "give a directory written by delta-arc sweep or delta-arc compare",
        )
    try:
        import pandas as pd
    except ImportError:
        raise DependencyError("read_table needs pandas: pip install pandas") from None
    parquet = directory / f"{stem}.parquet"
    if parquet.is_file():
        try:
            return pd.read_parquet(parquet)
        except ImportError:
            pass  # no pyarrow: the CSV holds the same table
    return pd.read_csv(directory / f"{stem}.csv")


def export(
    source: str | Path,
    format: str | None = None,
    out: str | Path | None = None,
    *,
    qpos: bool = False,
    overwrite: bool = False,
) -> Path:
    """Writes a run's log (or a sweep's or comparison's table) as CSV or Parquet.

    Args:
        source: A run directory (or its ``log.npz``), a sweep or a comparison directory.
        format: ``"csv"`` or ``"parquet"``; default: the suffix of ``out``, else csv.
        out: The file to write; default: ``log.<format>`` in the run directory, or
            ``results.<format>`` / ``comparison.<format>`` in the sweep's.
        qpos: Also export the MuJoCo qpos columns of a log.
        overwrite: Replace an existing ``out`` (default: refuse it).

    Returns:
        The path written (for a table already in that format: that file).

    Raises:
        UnknownNameError: For a format not offered (lists them).
        ConfigError: For an ``out`` whose suffix names another format.
        InputFileError: For a source that holds no log or table.
        OutputError: For an existing ``out`` without ``overwrite``.
        DependencyError: Parquet without pyarrow.
    """
    from delta_arc.errors import ConfigError

    source = Path(source)
    target = Path(out) if out is not None else None
    if format is None:
        suffix = target.suffix.lstrip(".").lower() if target is not None else ""
        format = suffix if suffix in FORMATS else "csv"
    if format not in FORMATS:
        raise UnknownNameError("export format", format, FORMATS)
    if target is not None and target.suffix.lstrip(".").lower() not in ("", format):
        raise ConfigError("out", str(target), f"a file ending in .{format} for format={format}")
    stem = table_stem(source) if source.is_dir() else None
    if stem is not None:
        return _export_table(source, stem, format, target, overwrite)
    from delta_arc.sim.runlog import RunLog

    log = RunLog.load(source)
    run_dir = source if source.is_dir() else source.parent
    target = target if target is not None else run_dir / f"log.{format}"
    _check_target(target, overwrite)
    if format == "parquet":
        import pyarrow.parquet as pq  # the DependencyError comes from to_arrow first

        table = log.to_arrow(qpos)
        _atomic(target, lambda tmp: pq.write_table(table, tmp))
    else:
        columns = log.columns(qpos)
        _atomic(target, lambda tmp: _write_csv(tmp, columns))
    return target


def _export_table(
    directory: Path, stem: str, format: str, target: Path | None, overwrite: bool
) -> Path:
    import shutil

    own = directory / f"{stem}.{format}"
    if target is None or target.absolute() == own.absolute():
        if own.is_file():
            return own
        target = own
    else:
        _check_target(target, overwrite)
    if format == "csv" or (own.is_file() and format == "parquet"):
        _atomic(target, lambda tmp: shutil.copyfile(own, tmp))
        return target
    frame = read_table(directory)
    _atomic(target, lambda tmp: frame.to_parquet(tmp, index=False))
    return target


def _check_target(target: Path, overwrite: bool) -> None:
    if target.is_dir():
        raise OutputError(target, "is a directory", "give a file name as `out`")
    if target.exists() and not overwrite:
        raise OutputError(
            target, "exists", "pass `overwrite=True` to replace it, or choose another `out`"
        )
    parent = target.parent if str(target.parent) else Path(".")
    if not parent.is_dir():
        raise OutputError(target, "its directory does not exist", "create it first")


def _atomic(target: Path, write) -> None:
    """Writes through a temporary file beside ``target``: never a half-written export."""
    tmp = target.with_name(f".{target.name}.tmp-{os.getpid()}{target.suffix}")
    try:
        write(tmp)
        tmp.replace(target)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def _write_csv(path: Path, columns: dict[str, Any]) -> None:
    names = list(columns)
    with path.open("w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(names)
        rows = zip(*(columns[n].tolist() for n in names), strict=True)
        writer.writerows(rows)  # float repr: the shortest text that reads back exactly
