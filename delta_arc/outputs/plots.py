"""Paper-style figures of runs: errors (fig. 3), rho_hat (fig. 4), torques (fig. 5), 3-D paths.

Every function takes run logs and returns a matplotlib Figure; `write_run_figures` saves the
set for one run. The Agg backend is selected on import (headless).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from delta_arc.sim.runlog import RunLog  # noqa: E402

ARM_COLOURS = ("tab:blue", "tab:orange", "tab:green")
LINESTYLES = ("-", "--", "-.", ":", (0, (3, 1, 1, 1)))


def tracking_errors(log: RunLog, title: str = "Trajectory tracking errors") -> plt.Figure:
    """Figure 3: r and r_dot per arm over time."""
    fig, axes = plt.subplots(2, 1, figsize=(7, 5.5), sharex=True)
    t = log["t"]
    for k in range(3):
        axes[0].plot(t, log.r[:, k], color=ARM_COLOURS[k], label=f"$r_{k + 1}$")
        axes[1].plot(t, log.r_dot[:, k], color=ARM_COLOURS[k], label=rf"$\dot r_{k + 1}$")
    axes[0].set_ylabel("r [rad]")
    axes[1].set_ylabel(r"$\dot r$ [rad/s]")
    axes[1].set_xlabel("t [s]")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", ncol=3, fontsize=8)
    axes[0].set_title(title)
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
    """Figure 5: motor torques over time."""
    fig, ax = plt.subplots(figsize=(7, 3.5))
    for k in range(3):
        ax.plot(log["t"], log["tau"][:, k], color=ARM_COLOURS[k], label=rf"$\tau_{k + 1}$")
    ax.set_xlabel("t [s]")
    ax.set_ylabel(r"$\tau$ [N m]")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper right", ncol=3, fontsize=8)
    fig.tight_layout()
    return fig


def paths_3d(logs: Mapping[str, RunLog], title: str = "End-effector paths") -> plt.Figure:
    """Figure 9 style: the desired path and the actual path of each run, in 3-D."""
    fig = plt.figure(figsize=(6.5, 5.5))
    ax = fig.add_subplot(projection="3d")
    first = next(iter(logs.values()))
    pd = first["platform_pos_d"]
    ax.plot(pd[:, 0], pd[:, 1], pd[:, 2], color="k", lw=2, label="desired")
    for k, (label, log) in enumerate(logs.items()):
        p = log["platform_pos"]
        ax.plot(p[:, 0], p[:, 1], p[:, 2], ls=LINESTYLES[k % len(LINESTYLES)], label=label)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.set_title(title)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def _compare_per_arm(logs: Mapping[str, RunLog], values, ylabel, title: str) -> plt.Figure:
    fig, axes = plt.subplots(3, 1, figsize=(7, 7), sharex=True)
    for k, (label, log) in enumerate(logs.items()):
        for arm in range(3):
            axes[arm].plot(
                log["t"], values(log)[:, arm], ls=LINESTYLES[k % len(LINESTYLES)], label=label
            )
    for arm, ax in enumerate(axes):
        ax.set_ylabel(ylabel(arm + 1))
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, ncol=2)
    axes[-1].set_xlabel("t [s]")
    axes[0].set_title(title)
    fig.tight_layout()
    return fig


def compare_errors(logs: Mapping[str, RunLog], rate: bool = False, title: str = "") -> plt.Figure:
    """Figures 10-11: r (or r_dot) of several runs over time, one panel per arm."""
    if rate:
        return _compare_per_arm(
            logs, lambda log: log.r_dot, lambda i: rf"$\dot r_{i}$ [rad/s]", title
        )
    return _compare_per_arm(logs, lambda log: log.r, lambda i: f"$r_{i}$ [rad]", title)


def compare_torques(logs: Mapping[str, RunLog], title: str = "") -> plt.Figure:
    """Figure 12: torques of several runs, one panel per motor."""
    return _compare_per_arm(logs, lambda log: log["tau"], lambda i: rf"$\tau_{i}$ [N m]", title)


def heatmap(
    x: np.ndarray, y: np.ndarray, values: np.ndarray, xlabel: str, ylabel: str, title: str
) -> plt.Figure:
    """Figures 6-8: a metric over a grid of two uncertainty bounds (values[i, j] at y[i], x[j])."""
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
                    fontsize=7,
                    color="w",
                )
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    fig.tight_layout()
    return fig


def write_run_figures(log: RunLog, directory: str | Path) -> list[Path]:
    """Saves the paper-style figures of one run as PNGs; returns their paths."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    figures = {
        "errors.png": tracking_errors(log),
        "rho_hat.png": rho_hat(log),
        "torques.png": torques(log),
        "path_3d.png": paths_3d({log.meta.get("controller", "actual"): log}),
    }
    paths = []
    for name, fig in figures.items():
        path = directory / name
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)
    return paths
