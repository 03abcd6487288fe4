"""Paper-style figures of runs: errors (fig. 3), rho_hat (fig. 4), torques (fig. 5), 3-D paths.

Every function takes run logs and returns a matplotlib Figure; `write_run_figures` saves the
set for one run, each as a PNG and a vector PDF (`save_figure`). The Agg backend is selected on
import (headless).

Where a transient hides what a claim is about, a figure has a second column zoomed on the
window that matters: the band after 1 s for tracking errors, the first 50 ms for torques.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.layout_engine import PlaceHolderLayoutEngine  # noqa: E402
from matplotlib.ticker import MaxNLocator  # noqa: E402

from delta_arc.sim.runlog import RunLog  # noqa: E402

ARM_COLOURS = ("tab:blue", "tab:orange", "tab:green")
LINESTYLES = ("-", "--", "-.", ":", (0, (3, 1, 1, 1)))
PNG_DPI = 150
SETTLED_AFTER_S = 1.0  # the claims about errors concern t >= 1 s
TORQUE_ZOOM_S = 0.05  # the torque peaks all happen in the first tens of ms

#: (first, last, column title) windows of the two-column time plots.
ERROR_WINDOWS = ((0.0, math.inf, "whole run"), (SETTLED_AFTER_S, math.inf, "after 1 s (zoom)"))
TORQUE_WINDOWS = (
    (0.0, TORQUE_ZOOM_S, "first 50 ms (zoom)"),
    (TORQUE_ZOOM_S, math.inf, "after 50 ms"),
)


def save_figure(fig: plt.Figure, png_path: str | Path, dpi: int = PNG_DPI) -> Path:
    """Saves ``fig`` as a PNG and, beside it, a vector PDF of the same name; closes it.

    Returns:
        The PNG path.
    """
    png_path = Path(png_path)
    decimate_lines(fig, dpi)
    if isinstance(fig.get_layout_engine(), PlaceHolderLayoutEngine):
        # `Figure.tight_layout` leaves this inert engine behind, and savefig runs a whole
        # dry-run draw first for a figure with any engine: twice the text layout, for nothing.
        fig.set_layout_engine(None)
    fig.savefig(png_path, dpi=dpi)
    fig.savefig(png_path.with_suffix(".pdf"))
    plt.close(fig)
    return png_path


def decimate_lines(fig: plt.Figure, dpi: float = PNG_DPI, oversample: float = 2.0) -> None:
    """Thins every long 2-D line of ``fig`` to what its axes can show, keeping each peak.

    A line plot cannot show more points than its axes have pixel columns: per column (at
    ``dpi``, times ``oversample`` for the vector PDF) a line keeps its first, lowest, highest
    and last point, in order (min/max-preserving, "M4"), so the drawn envelope, every peak and
    the ends stay as they were; only points that fall on the same column go. Lines with few
    points, markers only, x not increasing (a path in space) or non-finite values are kept
    whole. The figures of a 10 s run at 4 kHz draw about 1/20 of the points.
    """
    scale = dpi / fig.dpi * oversample
    for ax in fig.axes:
        if getattr(ax, "name", "") != "rectilinear":
            continue
        ax.get_xlim()  # settles the autoscaled limits the pixels come from
        for line in ax.get_lines():
            x = np.asarray(line.get_xdata(), dtype=float)
            y = np.asarray(line.get_ydata(), dtype=float)
            if len(x) < 64 or line.get_linestyle() in ("None", "", " ") or len(x) != len(y):
                continue
            if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y)) and np.all(np.diff(x) >= 0)):
                continue
            columns = ax.transData.transform(np.column_stack([x, y]))[:, 0] * scale
            keep = _m4(np.floor(columns).astype(np.int64), y)
            if len(keep) < len(x):
                line.set_data(x[keep], y[keep])


def _m4(column: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Indices (sorted) of the first, min, max and last point of each run of equal ``column``."""
    starts = np.flatnonzero(np.r_[True, column[1:] != column[:-1]])
    ends = np.r_[starts[1:], len(column)] - 1
    lo = np.minimum.reduceat(y, starts)
    hi = np.maximum.reduceat(y, starts)
    group = np.repeat(np.arange(len(starts)), np.diff(np.r_[starts, len(column)]))
    first_lo = np.full(len(starts), len(y))
    first_hi = np.full(len(starts), len(y))
    idx = np.arange(len(y))
    np.minimum.at(first_lo, group[y == lo[group]], idx[y == lo[group]])
    np.minimum.at(first_hi, group[y == hi[group]], idx[y == hi[group]])
    return np.unique(np.concatenate([starts, ends, first_lo, first_hi]))


def _window(t: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """Boolean mask of the ticks in [lo, hi] (lo inclusive; the whole run when nothing is)."""
    mask = (t >= lo) & (t <= hi)
    return mask if mask.any() else np.ones_like(t, dtype=bool)


def _time_columns(
    rows: int, windows, title: str, height_per_row: float = 2.3
) -> tuple[plt.Figure, np.ndarray]:
    fig, axes = plt.subplots(
        rows, len(windows), figsize=(10, 0.8 + height_per_row * rows), squeeze=False
    )
    for col, (_, _, name) in enumerate(windows):
        axes[0, col].set_title(name, fontsize=9)
        axes[-1, col].set_xlabel("t [s]")
    if title:
        fig.suptitle(title)
    return fig, axes


def tracking_errors(log: RunLog, title: str = "Trajectory tracking errors") -> plt.Figure:
    """Figure 3: r and r_dot per arm over time; right column: the band after 1 s, zoomed."""
    fig, axes = _time_columns(2, ERROR_WINDOWS, title)
    t = log["t"]
    for col, (lo, hi, _) in enumerate(ERROR_WINDOWS):
        w = _window(t, lo, hi)
        for k in range(log.r.shape[1]):  # one line per actuated joint (3 on the Delta)
            colour = ARM_COLOURS[k % len(ARM_COLOURS)]
            axes[0, col].plot(t[w], log.r[w, k], color=colour, label=f"$r_{k + 1}$")
            axes[1, col].plot(t[w], log.r_dot[w, k], color=colour, label=rf"$\dot r_{k + 1}$")
    axes[0, 0].set_ylabel("r [rad]")
    axes[1, 0].set_ylabel(r"$\dot r$ [rad/s]")
    for ax in axes.flat:
        ax.grid(alpha=0.3)
    for ax in axes[:, 0]:
        ax.legend(loc="upper right", ncol=3, fontsize=8)
    fig.tight_layout()
    return fig


def rho_hat(log: RunLog, title: str = r"Adaptive parameter $\hat\rho$") -> plt.Figure:
    """Figure 4: rho_hat over time, its maximum marked."""
    fig, ax = plt.subplots(figsize=(7, 3.5))
    t, rho = log["t"], log["rho_hat"]
    ax.plot(t, rho, color="tab:purple")
    if np.isfinite(rho).any():
        k = int(np.nanargmax(rho))
        ax.plot(t[k], rho[k], "o", color="tab:red")
        ax.annotate(
            f"max {rho[k]:.3f} at {t[k]:.2f} s",
            (t[k], rho[k]),
            textcoords="offset points",
            xytext=(8, -12),
            fontsize=8,
        )
    ax.set_xlabel("t [s]")
    ax.set_ylabel(r"$\hat\rho$")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def torques(log: RunLog, title: str = r"Control torques $\tau$") -> plt.Figure:
    """Figure 5: motor torques over time; left: the first 50 ms, where the peak is, zoomed."""
    fig, axes = _time_columns(1, TORQUE_WINDOWS, title, height_per_row=3.0)
    t = log["t"]
    for col, (lo, hi, _) in enumerate(TORQUE_WINDOWS):
        w = _window(t, lo, hi)
        for k in range(log["tau"].shape[1]):
            colour = ARM_COLOURS[k % len(ARM_COLOURS)]
            axes[0, col].plot(t[w], log["tau"][w, k], color=colour, label=rf"$\tau_{k + 1}$")
        axes[0, col].grid(alpha=0.3)
    axes[0, 0].set_ylabel(r"$\tau$ [N m]")
    axes[0, 0].legend(loc="upper right", ncol=3, fontsize=8)
    fig.tight_layout()
    return fig


def paths_3d(
    logs: Mapping[str, RunLog],
    title: str = "End-effector paths",
    failures: Mapping[str, tuple[float, str]] | None = None,
) -> plt.Figure:
    """Figure 9 style: the desired path and each run's actual path in 3-D, equal aspect.

    Start and end of each path are marked. With ``failures``, a second panel shows the Cartesian
    error of every run over time (log scale) with each failure marked.

    Args:
        logs: label -> run log (the first one's desired path is drawn).
        title: Figure title.
        failures: label -> (time [s], reason) of runs that diverged.
    """
    failures = dict(failures or {})
    fig = plt.figure(figsize=(11, 5.5) if failures else (6.5, 6))
    ax = fig.add_subplot(1, 2 if failures else 1, 1, projection="3d")
    first = next(iter(logs.values()))
    pd = first["platform_pos_d"]
    ax.plot(pd[:, 0], pd[:, 1], pd[:, 2], color="k", lw=2, label="desired")
    points = [pd]
    for k, (label, log) in enumerate(logs.items()):
        p = log["platform_pos"]
        p = p[np.all(np.isfinite(p), axis=1)]
        if len(p) == 0:
            continue
        (line,) = ax.plot(
            p[:, 0], p[:, 1], p[:, 2], ls=LINESTYLES[k % len(LINESTYLES)], label=label
        )
        colour = line.get_color()
        ax.scatter(*p[0], marker="o", s=30, color=colour, depthshade=False)
        ax.scatter(*p[-1], marker="s", s=30, color=colour, depthshade=False)
        if label in failures:
            t_fail, _ = failures[label]
            ax.scatter(*p[-1], marker="X", s=120, color="tab:red", depthshade=False, zorder=5)
            ax.text(*p[-1], f"  {label} diverges\n  at {t_fail:.2f} s", color="tab:red", fontsize=8)
        points.append(p)
    ax.scatter([], [], marker="o", color="0.3", label="start")
    ax.scatter([], [], marker="s", color="0.3", label="end")
    everything = np.concatenate(points)
    low, high = everything.min(axis=0), everything.max(axis=0)
    span = np.maximum(high - low, 1e-3)
    ax.set_box_aspect(tuple(span))  # equal scale on x, y and z: no exaggerated height
    for axis, name in zip((ax.xaxis, ax.yaxis, ax.zaxis), "xyz", strict=True):
        axis.set_major_locator(MaxNLocator(4))
        axis.set_label_text(f"{name} [m]", fontsize=9)
    ax.tick_params(labelsize=7, pad=1)
    ax.set_title(title if not failures else "paths (equal scale)", fontsize=10)
    ax.legend(fontsize=8, loc="upper left")
    if failures:
        err_ax = fig.add_subplot(1, 2, 2)
        for k, (label, log) in enumerate(logs.items()):
            err = np.linalg.norm(log["platform_pos"] - log["platform_pos_d"], axis=1)
            err_ax.semilogy(log["t"], err, ls=LINESTYLES[k % len(LINESTYLES)], label=label)
        for label, (t_fail, reason) in failures.items():
            err_ax.axvline(t_fail, color="tab:red", ls=":")
            err_ax.annotate(
                f"{label} diverges\nat {t_fail:.2f} s:\n{reason.split(':')[0]}",
                (t_fail, 0.5),
                xycoords=("data", "axes fraction"),
                xytext=(6, 0),
                textcoords="offset points",
                color="tab:red",
                fontsize=8,
                wrap=True,
            )
        err_ax.set_xlabel("t [s]")
        err_ax.set_ylabel(r"$|p - p_d|$ [m]")
        err_ax.set_title("Cartesian error", fontsize=10)
        err_ax.grid(alpha=0.3, which="both")
        err_ax.legend(fontsize=8, loc="lower right")
        fig.suptitle(title)
    fig.tight_layout()
    return fig


def _compare_per_arm(
    logs: Mapping[str, RunLog], values, ylabel, title: str, windows, peaks: bool = False
) -> plt.Figure:
    fig, axes = _time_columns(3, windows, title)
    for k, (label, log) in enumerate(logs.items()):
        t, v = log["t"], values(log)
        text = label
        if peaks and np.isfinite(v).any():
            text = f"{label}: peak {np.nanmax(np.abs(v)):.1f}"
        for col, (lo, hi, _) in enumerate(windows):
            w = _window(t, lo, hi)
            for arm in range(3):
                (line,) = axes[arm, col].plot(
                    t[w],
                    v[w, arm],
                    ls=LINESTYLES[k % len(LINESTYLES)],
                    label=text if arm == 0 else None,
                )
                if peaks and col == 0 and np.isfinite(v[w, arm]).any():
                    i = int(np.nanargmax(np.abs(v[w, arm])))
                    axes[arm, col].plot(t[w][i], v[w, arm][i], "o", ms=4, color=line.get_color())
    for arm in range(3):
        axes[arm, 0].set_ylabel(ylabel(arm + 1))
    for ax in axes.flat:
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7, ncol=1 if peaks else 2)
    fig.tight_layout()
    return fig


def compare_errors(logs: Mapping[str, RunLog], rate: bool = False, title: str = "") -> plt.Figure:
    """Figures 10-11: r (or r_dot) of several runs, one row per arm; right: after 1 s, zoomed."""
    if rate:
        return _compare_per_arm(
            logs, lambda log: log.r_dot, lambda i: rf"$\dot r_{i}$ [rad/s]", title, ERROR_WINDOWS
        )
    return _compare_per_arm(
        logs, lambda log: log.r, lambda i: f"$r_{i}$ [rad]", title, ERROR_WINDOWS
    )


def compare_torques(logs: Mapping[str, RunLog], title: str = "") -> plt.Figure:
    """Figure 12: torques of several runs, one row per motor; left: the first 50 ms, zoomed.

    Each run's peak |tau| over all motors [N m] is in the legend and marked per motor.
    """
    return _compare_per_arm(
        logs,
        lambda log: log["tau"],
        lambda i: rf"$\tau_{i}$ [N m]",
        title,
        TORQUE_WINDOWS,
        peaks=True,
    )


def heatmap(
    x: np.ndarray, y: np.ndarray, values: np.ndarray, xlabel: str, ylabel: str, title: str
) -> plt.Figure:
    """Figures 6-8: a metric over a grid of two uncertainty bounds (values[i, j] at y[i], x[j]).

    Ticks sit at the cell centres (the grid values); each number is drawn black or white by the
    luminance of its cell's colour.
    """
    fig, ax = plt.subplots(figsize=(5.5, 4.5))
    mesh = ax.pcolormesh(x, y, values, shading="nearest", cmap="viridis")
    fig.colorbar(mesh, ax=ax, label=r"$\hat\rho_{max}$")
    for i in range(len(y)):
        for j in range(len(x)):
            if np.isfinite(values[i, j]):
                ax.text(
                    x[j],
                    y[i],
                    f"{values[i, j]:.3f}",
                    ha="center",
                    va="center",
                    fontsize=8,
                    color=text_colour(mesh.cmap(mesh.norm(values[i, j]))),
                )
    ax.set_xticks(x, [f"{v:.2f}" for v in x])
    ax.set_yticks(y, [f"{v:.2f}" for v in y])
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    fig.tight_layout()
    return fig


def text_colour(rgba) -> str:
    """``"k"`` or ``"w"``: whichever reads better on a background of colour ``rgba`` (0-1)."""
    r, g, b = (float(c) for c in rgba[:3])
    luminance = 0.2126 * r + 0.7152 * g + 0.0722 * b  # Rec. 709 weights
    return "k" if luminance > 0.45 else "w"


#: signal -> axis label of the controllers' own signals (others: their name and unit).
SIGNAL_LABELS = {"rho_hat": r"$\hat\rho$ [-]", "gamma_bound": r"$\Gamma$ [N m]"}


def _signal_label(name: str, log: RunLog) -> str:
    from delta_arc.sim.runlog import UNITS

    if name in SIGNAL_LABELS:
        return SIGNAL_LABELS[name]
    unit = {**UNITS, **(log.meta.get("units") or {})}.get(name)
    return f"{name} [{unit}]" if unit else name


def signal(log: RunLog, name: str) -> plt.Figure:
    """One signal the controller logs (``gamma_bound``, ...) over time."""
    fig, ax = plt.subplots(figsize=(7, 3.5))
    values = log[name].reshape(log.size, -1)
    for k in range(values.shape[1]):
        ax.plot(log["t"], values[:, k], label=f"{name}_{k + 1}" if values.shape[1] > 1 else None)
    if values.shape[1] > 1:
        ax.legend(fontsize=8, loc="best")
    ax.set_xlabel("t [s]")
    ax.set_ylabel(_signal_label(name, log))
    ax.set_title(f"Controller signal {name}")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def compare_signal(logs: Mapping[str, RunLog], name: str) -> plt.Figure:
    """A signal of several runs' controllers (only those that log it) over time."""
    fig, ax = plt.subplots(figsize=(8, 3.8))
    first = next(iter(logs.values()))
    for k, (label, log) in enumerate(logs.items()):
        values = log[name].reshape(log.size, -1)
        for j in range(values.shape[1]):
            suffix = f" ({name}_{j + 1})" if values.shape[1] > 1 else ""
            ax.plot(
                log["t"], values[:, j], ls=LINESTYLES[k % len(LINESTYLES)], label=label + suffix
            )
    ax.set_xlabel("t [s]")
    ax.set_ylabel(_signal_label(name, first))
    ax.set_title(f"Controller signal {name}")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    fig.tight_layout()
    return fig


def compare_cartesian_errors(
    logs: Mapping[str, RunLog], title: str = "Cartesian tracking error"
) -> plt.Figure:
    """|p - p_d| of several runs over time (log scale)."""
    fig, ax = plt.subplots(figsize=(8, 3.8))
    for k, (label, log) in enumerate(logs.items()):
        err = np.linalg.norm(log["platform_pos"] - log["platform_pos_d"], axis=1)
        ax.semilogy(log["t"], err, ls=LINESTYLES[k % len(LINESTYLES)], label=label)
    ax.set_xlabel("t [s]")
    ax.set_ylabel(r"$|p - p_d|$ [m]")
    ax.set_title(title)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8, loc="best")
    fig.tight_layout()
    return fig


def mark_divergences(fig: plt.Figure, divergences: Mapping[str, tuple[float, str]]) -> None:
    """A dotted red line at each run's divergence time on every time axis of ``fig``.

    The time is written on the axes of the figure's first row.
    """
    for ax in fig.axes:
        spec = ax.get_subplotspec()
        if hasattr(ax, "get_zlim") or spec is None:  # a 3-D view or a colour bar: no time
            continue
        lo, hi = ax.get_xlim()
        for label, (t_fail, _) in divergences.items():
            if not (math.isfinite(t_fail) and lo <= t_fail <= hi):
                continue
            ax.axvline(t_fail, color="k", ls=":", lw=1.2)
            if spec.is_first_row():
                ax.annotate(
                    f"{label} diverges at {t_fail:.2f} s",
                    (t_fail, 0.98),
                    xycoords=("data", "axes fraction"),
                    xytext=(3, -3),
                    textcoords="offset points",
                    va="top",
                    color="k",
                    fontsize=7,
                )


def write_run_figures(log: RunLog, directory: str | Path) -> list[Path]:
    """Saves the figures of one run as PNGs and PDFs; returns the PNG paths.

    Errors, torques and the 3-D path always; one figure per signal the controller logs
    (``rho_hat`` and ``gamma_bound`` for ARC, none for PD: no empty plot).
    """
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    controller = str(log.meta.get("controller", "run"))
    figures = {"errors.png": tracking_errors(log)}
    for name in log.controller_signals():
        figures[f"{name}.png"] = rho_hat(log) if name == "rho_hat" else signal(log, name)
    figures["torques.png"] = torques(log)
    figures["path_3d.png"] = paths_3d({f"{controller.upper()} (actual)": log})
    every = int(log.meta.get("kept_every", 1))
    if every > 1:  # a long run's figures are drawn from a decimated copy of its log
        for fig in figures.values():
            fig.text(0.01, 0.005, f"one logged row in {every} shown", fontsize=7, color="0.4")
    return [save_figure(fig, directory / name) for name, fig in figures.items()]
