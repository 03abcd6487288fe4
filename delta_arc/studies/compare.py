"""Controllers side by side: every controller on the same scenario and seeds, one report.

`compare` runs each controller of a list on one scenario (and ``seeds`` seeds) through the
sweep machinery (`delta_arc.studies.sweep`, so on any executor: serial, process, Dask) and writes
one directory, as a transaction (`delta_arc.outputs.run_dir.RunDirectory`)::

    comparison.csv, comparison.parquet   one row per run: controller, seed, status, metrics
    table.md                             the markdown table of report.md (the README's)
    report.md                            the table, the figures, divergences, provenance
    figures/joint_error.png|pdf          r of every controller, one row per joint
    figures/cartesian_error.png|pdf      |p - p_d| over time, log scale
    figures/torque.png|pdf               tau of every controller, one row per motor
    figures/signal_<name>.png|pdf        each signal a controller logs (rho_hat, ...), for
                                         the controllers that log it
    runs/                                the sweep: results.csv, points/<id>/ (summary, log)

The figures show each controller's first seed; divergences are marked with their time.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from delta_arc.errors import ConfigError, DeltaArcError, UnknownNameError
from delta_arc.sim import scenario as sc

if TYPE_CHECKING:
    from delta_arc.sim.runlog import RunLog
    from delta_arc.studies.sweep import SweepResult

#: (summary key, column title) of the markdown table, in order.
TABLE_METRICS = (
    ("rms_joint_error_rad_after_1s", "rms r after 1 s [rad]"),
    ("max_joint_error_rad_after_1s", "max abs r after 1 s [rad]"),
    ("max_cartesian_error_m_after_1s", "max Cartesian error after 1 s [m]"),
    ("max_abs_torque_nm", "peak abs tau [N m]"),
    ("max_rho_hat", "max rho_hat"),
)

#: Columns of comparison.csv before the summary metrics.
LEADING_COLUMNS = ("controller", "kind", "seed", "status", "diverged_at_s", "error", "point_id")


@dataclass(frozen=True)
class Comparison:
    """What `compare` ran and wrote.

    Attributes:
        out_dir: The comparison directory.
        labels: ``{kind: label}`` of the controllers, in the order given.
        table: One row per run (controller, seed): the `LEADING_COLUMNS` and every metric.
        paths: ``{"csv", "parquet", "table", "report", "runs", <figure name>}`` -> path.
        interrupted: Whether Ctrl-C stopped it (the table holds what finished).
    """

    out_dir: Path
    labels: Mapping[str, str]
    table: tuple[dict[str, Any], ...]
    paths: Mapping[str, Path] = field(default_factory=dict)
    interrupted: bool = False

    def markdown(self) -> str:
        """The markdown table of report.md (one row per controller; seeds aggregated)."""
        return markdown_table(self.table, list(self.labels.values()))


def parse_controllers(text: str | Sequence[str]) -> list[str]:
    """``"arc,pd,examples/sliding_mode.py:SlidingMode"`` -> the kinds, each checked.

    A ``path/to/file.py:Class`` is made absolute, so every worker finds it.

    Raises:
        UnknownNameError: For a kind that names no controller (lists the valid ones).
        ConfigError: For an empty list, a repeated kind, or a class that does not load.
    """
    from delta_arc.control.registry import BUILTIN_CONTROLLERS, controller_class, plugin_names

    pieces = text.split(",") if isinstance(text, str) else list(text)
    kinds = [p.strip() for p in pieces if p.strip()]
    if not kinds:
        raise ConfigError("controllers", text, "a comma-separated list, e.g. arc,pd")
    resolved = []
    for kind in kinds:
        kind = sc.resolve_path("controller.kind", kind)  # a file: relative to the cwd
        try:
            controller_class(kind)
        except UnknownNameError:
            valid = [*BUILTIN_CONTROLLERS, *plugin_names(), "package.module:Class", "file.py:Class"]
            raise UnknownNameError("controller in `controllers`", kind, valid) from None
        if kind in resolved:
            raise ConfigError("controllers", text, "each controller once", f"{kind} repeats")
        resolved.append(kind)
    return resolved


def label(kind: str) -> str:
    """A short name for a kind: the built-in's name, or the class name of ``...:Class``."""
    return kind.rpartition(":")[2] if ":" in kind else kind


def compare(
    controllers: str | Sequence[str],
    out_dir: str | Path,
    *,
    scenario: str | Path | sc.Scenario = "paper",
    overrides: Mapping[str, Any] | None = None,
    seeds: int = 1,
    executor: str = "serial",
    dask: str | None = None,
    max_workers: int | None = None,
    overwrite: bool = False,
    progress: bool = False,
    log: Callable[[str], None] | None = None,
) -> Comparison:
    """Runs every controller on the same scenario and seeds; writes the comparison directory.

    Args:
        controllers: Kinds (``"arc"``, ``"pd"``, ``"file.py:Class"``, ...) or a comma list.
        out_dir: The comparison directory (see the module docstring); refused if it is not
            empty, unless ``overwrite`` (which replaces it whole once the comparison is done).
        scenario: Shipped scenario name, TOML file, or a `Scenario`.
        overrides: ``{"section.key": value}`` applied to the scenario for every controller.
        seeds: Runs per controller, with ``run.seed`` = 0, 1, ..., seeds - 1 (1: the
            scenario's own seed).
        executor: ``"serial"``, ``"process"`` or ``"dask"`` (`delta_arc.studies.sweep`).
        dask: Dask scheduler address or ``"local"`` (with the dask executor).
        max_workers: Processes or local Dask workers.
        overwrite: Replace a non-empty ``out_dir``.
        progress: A progress bar on stderr.
        log: Called with a line for each phase (e.g. ``print``).

    Raises:
        UnknownNameError: For an unknown controller (lists the valid ones) or executor.
        ConfigError: For a bad override or ``seeds`` < 1 (before anything runs).
        OutputError: For an ``out_dir`` that cannot be written.
    """
    from delta_arc.outputs.run_dir import RunDirectory
    from delta_arc.studies import sweep

    say = log or (lambda line: None)
    kinds = parse_controllers(controllers)
    if isinstance(seeds, bool) or not isinstance(seeds, int) or seeds < 1:
        raise ConfigError("seeds", seeds, "a whole number >= 1")
    base = scenario if isinstance(scenario, sc.Scenario) else sc.load(scenario)
    base = base.with_overrides(dict(overrides or {}))
    grid: dict[str, list[Any]] = {"controller.kind": kinds}
    if seeds > 1:
        grid["run.seed"] = list(range(seeds))
    spec = sweep.SweepSpec(base=base, grid=grid, save_logs=True, name="compare")
    spec.expand()  # every point validated before the directory is taken
    labels = _labels(kinds)
    run_dir = RunDirectory(out_dir, overwrite=overwrite)
    try:
        say(f"{len(kinds)} controllers x {seeds} seed(s) on {base.name} ({executor})")
        result = sweep.run_sweep(
            spec,
            run_dir.path / "runs",
            executor=executor,
            dask=dask,
            progress=progress,
            max_workers=max_workers,
        )
        say("figures and report")
        table = _table(result, labels)
        paths = _write(run_dir.path, result, table, labels, base)
    except BaseException:
        run_dir.abort()
        raise
    out = run_dir.commit()
    paths = {name: out / path.relative_to(run_dir.path) for name, path in paths.items()}
    return Comparison(out, labels, table, paths, result.interrupted)


def _labels(kinds: Sequence[str]) -> dict[str, str]:
    labels: dict[str, str] = {}
    for kind in kinds:
        name = label(kind)
        if name in labels.values():
            name = f"{name} ({len(labels) + 1})"
        labels[kind] = name
    return labels


def _table(result: SweepResult, labels: Mapping[str, str]) -> tuple[dict[str, Any], ...]:
    rows = []
    for point, row in zip(result.spec.expand(), result.rows_in_spec_order(), strict=True):
        if row is None:
            continue  # interrupted before it ran
        kind = point.scenario.controller.kind
        out = {
            "controller": labels[kind],
            "kind": kind,
            "seed": point.scenario.run.seed,
            "status": row["status"],
            "diverged_at_s": row.get("diverged_at_s"),
            "error": row.get("error"),
            "point_id": row["point_id"],
        }
        for key, value in row.items():
            if key not in out and key not in ("controller.kind", "run.seed", "provenance"):
                out[key] = value
        rows.append(out)
    return tuple(rows)


def _number(value: Any) -> float:
    return (
        float(value) if isinstance(value, int | float) and not isinstance(value, bool) else math.nan
    )


def markdown_table(table: Sequence[Mapping[str, Any]], labels: Sequence[str]) -> str:
    """One row per controller: the `TABLE_METRICS` (mean over seeds) and the outcome.

    A metric no run of a controller has (rho_hat of a non-adaptive one, an error after 1 s of
    a run that diverged before) is ``-``; the max rho_hat column is left out when no
    controller adapts.
    """
    metrics = [
        (key, title)
        for key, title in TABLE_METRICS
        if key != "max_rho_hat" or any(math.isfinite(_number(r.get(key))) for r in table)
    ]
    lines = [
        "| controller | " + " | ".join(title for _, title in metrics) + " | outcome |",
        "|---|" + "---:|" * len(metrics) + "---|",
    ]
    for name in labels:
        rows = [r for r in table if r["controller"] == name]
        if not rows:
            continue
        cells = []
        for key, _ in metrics:
            values = [_number(r.get(key)) for r in rows]
            finite = [v for v in values if math.isfinite(v)]
            cells.append(f"{sum(finite) / len(finite):.4g}" if finite else "-")
        lines.append(f"| {name} | " + " | ".join(cells) + f" | {_outcome(rows)} |")
    return "\n".join(lines) + "\n"


def _outcome(rows: Sequence[Mapping[str, Any]]) -> str:
    failed = [r for r in rows if r["status"] == "failed"]
    diverged = [r for r in rows if r["status"] == "diverged"]
    if len(rows) == 1:
        row = rows[0]
        if failed:
            return f"failed: {row['error']}"
        if diverged:
            return (
                f"diverged at {_number(row['diverged_at_s']):.2f} s: {row.get('divergence_reason')}"
            )
        return "tracks"
    parts = [f"{len(rows) - len(failed) - len(diverged)}/{len(rows)} seeds track"]
    if diverged:
        times = ", ".join(f"{_number(r['diverged_at_s']):.2f}" for r in diverged)
        parts.append(f"{len(diverged)} diverged (at {times} s)")
    if failed:
        parts.append(f"{len(failed)} failed")
    return "; ".join(parts)


def _drawn_runs(
    result: SweepResult, table: Sequence[Mapping[str, Any]], labels: Mapping[str, str]
) -> dict[str, tuple[Mapping[str, Any], RunLog]]:
    """The (row, log) per label of the controller's first seed that logged anything."""
    drawn: dict[str, tuple[Mapping[str, Any], RunLog]] = {}
    for name in labels.values():
        for row in table:
            if row["controller"] != name or row["status"] == "failed":
                continue
            try:
                log = result.log(row["point_id"])
            except DeltaArcError:
                continue
            if log.size:
                drawn[name] = (row, log)
                break
    return drawn


def _write(
    tmp: Path,
    result: SweepResult,
    table: tuple[dict[str, Any], ...],
    labels: Mapping[str, str],
    scenario: sc.Scenario,
) -> dict[str, Path]:
    from delta_arc.studies.sweep import write_table

    columns = list(LEADING_COLUMNS)
    for row in table:
        columns += [k for k in row if k not in columns]
    paths: dict[str, Path] = {"runs": tmp / "runs"}
    paths.update(write_table(table, columns, tmp, stem="comparison"))
    drawn = _drawn_runs(result, table, labels)
    logs = {name: log for name, (_, log) in drawn.items()}
    divergences = {
        name: (_number(row["diverged_at_s"]), str(row.get("divergence_reason")))
        for name, (row, _) in drawn.items()
        if row["status"] == "diverged"
    }
    figures = _write_figures(tmp / "figures", logs, divergences) if logs else {}
    paths.update(figures)
    markdown = markdown_table(table, list(labels.values()))
    paths["table"] = tmp / "table.md"
    paths["table"].write_text(markdown)
    paths["report"] = tmp / "report.md"
    paths["report"].write_text(
        _report(scenario, result, table, markdown, figures, divergences, tmp)
    )
    return paths


def _write_figures(
    directory: Path, logs: Mapping[str, RunLog], divergences: Mapping[str, tuple[float, str]]
) -> dict[str, Path]:
    from delta_arc.outputs import plots

    directory.mkdir(parents=True, exist_ok=True)
    figures = {
        "joint_error": plots.compare_errors(logs, title="Joint tracking error r"),
        "cartesian_error": plots.compare_cartesian_errors(logs),
        "torque": plots.compare_torques(logs, title=r"Control torques $\tau$"),
    }
    signals = list(dict.fromkeys(s for log in logs.values() for s in log.controller_signals()))
    for signal in signals:
        logged = {k: log for k, log in logs.items() if signal in log.controller_signals()}
        figures[f"signal_{signal}"] = plots.compare_signal(logged, signal)
    for fig in figures.values():
        plots.mark_divergences(fig, divergences)
    return {
        name: plots.save_figure(fig, directory / f"{name}.png") for name, fig in figures.items()
    }


def _report(
    scenario: sc.Scenario,
    result: SweepResult,
    table: Sequence[Mapping[str, Any]],
    markdown: str,
    figures: Mapping[str, Path],
    divergences: Mapping[str, tuple[float, str]],
    tmp: Path,
) -> str:
    seeds = sorted({row["seed"] for row in table})
    lines = [
        "# Controllers compared",
        "",
        f"Scenario `{scenario.name}`, {scenario.run.duration:g} s at "
        f"{scenario.run.control_rate_hz:g} Hz on the `{scenario.run.plant}` plant, nominal model "
        f"`{scenario.controller.nominal_model}`; seeds {', '.join(map(str, seeds))}. Every "
        "controller ran the same scenario (`runs/spec.json`); metrics are means over the seeds.",
        "",
        markdown,
    ]
    if result.interrupted:
        lines += ["**Interrupted**: the table holds the runs that finished.", ""]
    diverged = [r for r in table if r["status"] == "diverged"]
    if diverged:
        lines += ["## Divergences", ""]
        lines += [
            f"- {r['controller']} (seed {r['seed']}): at {_number(r['diverged_at_s']):.3f} s, "
            f"{r.get('divergence_reason')}"
            for r in diverged
        ]
        lines.append("")
    failed = [r for r in table if r["status"] == "failed"]
    if failed:
        lines += ["## Failures", ""]
        lines += [f"- {r['controller']} (seed {r['seed']}): {r['error']}" for r in failed]
        lines.append("")
    if figures:
        lines += ["## Figures", "", f"Each controller's first seed (seed {seeds[0]})."]
        if divergences:
            lines[-1] += " A dotted black line marks where a run diverged."
        lines.append("")
        for name, path in figures.items():
            rel = path.relative_to(tmp)
            lines += [f"![{name}]({rel.as_posix()})", ""]
    lines += _provenance_lines(result, table)
    return "\n".join(lines) + "\n"


def _provenance_lines(result: SweepResult, table: Sequence[Mapping[str, Any]]) -> list[str]:
    lines = [
        "## Provenance",
        "",
        "| controller | seed | run | delta_arc | git commit | scenario sha256 |",
        "|---|---:|---|---|---|---|",
    ]
    libraries: dict[str, set[str]] = {}
    for row in table:
        prov = _point_provenance(result.out_dir / "points" / row["point_id"])
        for name, version in (prov.get("libraries") or {}).items():
            libraries.setdefault(name, set()).add(str(version))
        lines.append(
            f"| {row['controller']} | {row['seed']} | `runs/points/{row['point_id'][:12]}...` | "
            f"{prov.get('delta_arc', '?')} | {prov.get('git_commit') or 'unknown'} | "
            f"`{str(prov.get('scenario_sha256') or '?')[:16]}` |"
        )
    if libraries:
        libs = ", ".join(f"{k} {' / '.join(sorted(v))}" for k, v in sorted(libraries.items()))
        lines += ["", f"Libraries: {libs}."]
    return [*lines, ""]


def _point_provenance(directory: Path) -> dict[str, Any]:
    try:
        summary = json.loads((directory / "summary.json").read_text())
    except (OSError, ValueError):
        return {}
    provenance = summary.get("provenance") if isinstance(summary, dict) else None
    return provenance if isinstance(provenance, dict) else {}
