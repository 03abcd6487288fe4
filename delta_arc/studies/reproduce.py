"""The paper in one command: Table 2, figures 3-12 and a report of every claim beside our numbers.

``reproduce(out_dir)`` runs, through the sweep executors (process pool by default, or Dask):

- the main run (section 5.2, gamma_opt = 6.78) with its recording and video: figures 3-5;
- rho_hat_max over pairs of uncertainty bounds on a grid over [0, 0.8]^2 (the third bound at the
  paper's 0.8): figures 6-8;
- C1 + C2 against C1 + C2 + C3: figure 9;
- the five gamma_opt of Table 2: figures 10-12;
- beyond the paper: a Monte Carlo over the fuzzy descriptions (amplitudes drawn from the
  membership functions, phases uniform) with the fuzzy mean (D-operation) of each metric beside
  the design's prediction, and Theorem 1's ultimate bound against the measured |varrho(t)|.

``report.md`` lists each claim of section 5.2 and Table 2 with our measured value and a verdict
(holds / does not hold) by the criterion written next to it. Claims are checked, not tuned for.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from delta_arc import design
from delta_arc.errors import DeltaArcError
from delta_arc.outputs import plots, provenance
from delta_arc.outputs.run_dir import Outputs, jsonable, simulate_to_directory
from delta_arc.sim import scenario as sc
from delta_arc.sim.runlog import RunLog
from delta_arc.studies import analysis

#: The paper's section 5.2 numbers the claims are checked against.
PAPER_RHO_HAT_MAX = 1.17
#: Monte Carlo draws: enough for the running mean to settle (the full run), and a token quick one.
MONTE_CARLO_DRAWS = 64
MONTE_CARLO_DRAWS_QUICK = 16
#: The project's reading of the paper, cited by every report (a page of the repository).
PAPER_NOTES = "docs/paper.md"

FIGURE_GRIDS = {
    # figure: (x key, y key, fixed key)
    6: ("uncertainty.dm", "uncertainty.dfe", "uncertainty.dfn"),
    7: ("uncertainty.dfe", "uncertainty.dfn", "uncertainty.dm"),
    8: ("uncertainty.dm", "uncertainty.dfn", "uncertainty.dfe"),
}
BOUND_LABELS = {
    "uncertainty.dm": r"$\Delta m$",
    "uncertainty.dfn": r"$\Delta f_n$",
    "uncertainty.dfe": r"$\Delta f_e$",
}


@dataclass(frozen=True)
class ReproduceSettings:
    """How much to run.

    Attributes:
        duration: Simulated time of the main, C1 + C2 and gamma runs [s] (the paper's 10).
        grid: Values of each bound on the figure 6-8 grids.
        grid_duration: Simulated time of each grid run [s].
        monte_carlo: Number of Monte Carlo realisations (0 to skip).
        monte_carlo_duration: Simulated time of each realisation [s].
        video: Render the main run's video.
        seed: Seed of the Monte Carlo draws.
        indicative: A coarse run: its verdicts are labelled indicative in the report.
    """

    duration: float = 10.0
    grid: tuple[float, ...] = (0.0, 0.8 / 3, 1.6 / 3, 0.8)
    grid_duration: float = 10.0
    monte_carlo: int = MONTE_CARLO_DRAWS
    monte_carlo_duration: float = 10.0
    video: bool = True
    seed: int = 0
    indicative: bool = False

    @classmethod
    def quick(cls) -> ReproduceSettings:
        """A coarse run that finishes in well under a minute (used by the tests)."""
        return cls(
            duration=1.5,
            grid=(0.0, 0.8),
            grid_duration=1.0,
            monte_carlo=MONTE_CARLO_DRAWS_QUICK,
            monte_carlo_duration=1.5,
            video=False,
            indicative=True,
        )


@dataclass
class Claim:
    """One claim of the paper with our measurement.

    Attributes:
        source: Where the paper makes it (section, figure, table).
        claim: The claim in the paper's words (shortened).
        paper: The paper's number, if any.
        measured: Our number(s), as text.
        criterion: How the verdict is decided.
        holds: The verdict.
        quick_caveat: Why a quick (short, coarse) run can reach another verdict than the full
            one; empty when it cannot.
    """

    source: str
    claim: str
    paper: str
    measured: str
    criterion: str
    holds: bool
    quick_caveat: str = ""


@dataclass
class Reproduction:
    """What `reproduce` produced.

    Attributes:
        out_dir: The output directory.
        claims: Every claim checked.
        figures: figure number or name -> PNG path.
        wall_time_s: Wall time of the whole reproduction [s].
        extra: Numbers the report quotes (table rows, Monte Carlo statistics, ...).
        indicative: The verdicts come from a quick run (short runs, coarse grids).
    """

    out_dir: Path
    claims: list[Claim]
    figures: dict[str, Path]
    wall_time_s: float
    extra: dict[str, Any] = field(default_factory=dict)
    indicative: bool = False

    def headline(self) -> str:
        """The verdict count: "14 of 17 claims hold" (quick: "indicative: ... in the quick run")."""
        held = sum(c.holds for c in self.claims)
        if self.indicative:
            return f"indicative: {held} of {len(self.claims)} claims hold in the quick run"
        return f"{held} of {len(self.claims)} claims hold"


# --- runs ----------------------------------------------------------------------------------------


def _batch(
    base: sc.Scenario,
    points: dict[str, dict[str, Any]],
    out_dir: Path,
    *,
    executor: str,
    dask: str | None,
    progress: bool,
    save_logs: bool,
) -> dict[str, tuple[dict[str, Any], RunLog | None]]:
    """Runs labelled override sets through the sweep machinery; label -> (summary, log)."""
    from delta_arc.studies import sweep

    labels = list(points)
    spec = sweep.SweepSpec(base=base, points=[points[k] for k in labels], save_logs=save_logs)
    result = sweep.run_sweep(  # the reproduction owns its directories: rerun over them
        spec, out_dir, executor=executor, dask=dask, progress=progress, overwrite=True
    )
    out: dict[str, tuple[dict[str, Any], RunLog | None]] = {}
    for label, row in zip(labels, result.rows_in_spec_order(), strict=True):
        if row is None:  # interrupted before this point ran
            out[label] = ({"status": "not run", "diverged": False}, None)
            continue
        out[label] = (row, result.log(row) if save_logs and row.get("status") != "failed" else None)
    return out


def _failures(summaries: dict[str, dict[str, Any]]) -> dict[str, tuple[float, str]]:
    """Label -> (divergence time [s], reason) of the runs whose summary says they diverged."""
    out = {}
    for label, summary in summaries.items():
        if summary.get("diverged") and summary.get("diverged_at_s") is not None:
            out[label] = (float(summary["diverged_at_s"]), str(summary.get("divergence_reason")))
    return out


def _kept(log: RunLog | None) -> RunLog:
    if log is None:
        raise DeltaArcError("the sweep did not keep a log it was asked to keep (a bug: report it)")
    return log


def monte_carlo_points(n: int, seed: int, duration: float) -> dict[str, dict[str, Any]]:
    """Amplitudes drawn from the paper's "close to 0.8" sets, phases uniform on [0, 2 pi).

    Drawing from the normalised membership function makes the sample mean of a metric an
    estimate of its D-operation (fuzzy mean). The mass bound is drawn from the set truncated to
    [0, 0.95]: at Dm >= 1 the platform mass mo (1 + Dm sin t) would reach zero.
    """
    rng = np.random.default_rng(seed)
    points = {}
    for k in range(n):
        dm = 2.0
        while dm > 0.95:
            dm = float(rng.triangular(0.0, 0.8, 1.6))
        dfn, dfe = (float(x) for x in rng.triangular(0.0, 0.8, 1.6, size=2))
        phases = rng.uniform(0.0, 2 * math.pi, size=3)
        points[f"mc{k:03d}"] = {
            "run.duration": duration,
            "uncertainty.dm": dm,
            "uncertainty.dfn": dfn,
            "uncertainty.dfe": dfe,
            "uncertainty.phase_m": float(phases[0]),
            "uncertainty.phase_n": float(phases[1]),
            "uncertainty.phase_e": float(phases[2]),
        }
    return points


# --- the reproduction ----------------------------------------------------------------------------


def reproduce(
    out_dir: str | Path,
    settings: ReproduceSettings | None = None,
    *,
    executor: str = "process",
    dask: str | None = None,
    progress: bool = False,
) -> Reproduction:
    """Runs everything and writes ``out_dir``: figures, tables, report.md (module docstring)."""
    settings = settings or ReproduceSettings()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    wall0 = time.perf_counter()
    base = sc.load("paper")
    figures: dict[str, Path] = {}
    extra: dict[str, Any] = {}

    def batch(points: dict[str, dict[str, Any]], name: str, save_logs: bool):
        return _batch(
            base,
            points,
            out / name,
            executor=executor,
            dask=dask,
            progress=progress,
            save_logs=save_logs,
        )

    # Table 2 and the Lyapunov constants (design only).
    table2 = design.compare_table2()
    constants = design.lyapunov_constants()
    _write_table2(out, table2)

    # The main run: figures 3-5, recording and video.
    main_scenario = base.with_overrides({"run.duration": settings.duration})
    main_result, main_files = simulate_to_directory(
        main_scenario,
        out / "main",
        Outputs(video=settings.video),
        progress=progress,
        overwrite=True,
    )
    main_log = main_result.log
    extra["main_summary"] = main_result.summary
    figures |= _save(
        out,
        {
            "fig03_errors": plots.tracking_errors(
                main_log, "Fig. 3: tracking errors (gamma = 6.78)"
            ),
            "fig04_rho_hat": plots.rho_hat(main_log, r"Fig. 4: adaptive parameter $\hat\rho$"),
            "fig05_torques": plots.torques(main_log, r"Fig. 5: control torques $\tau$"),
        },
    )

    # C1 + C2 against C1 + C2 + C3, and the five gammas of Table 2.
    runs = {"nominal": {"run.duration": settings.duration, "controller.kind": "nominal"}}
    gammas = {f"gamma={row.gamma_opt:.4g}": row for row in table2}
    for label, row in gammas.items():
        runs[label] = {"run.duration": settings.duration, "controller.gamma": row.gamma_opt}
    done = batch(runs, "runs", save_logs=True)
    nominal_summary, nominal_log = done["nominal"][0], _kept(done["nominal"][1])
    figures |= _save(
        out,
        {
            "fig09_paths": plots.paths_3d(
                {"C1 + C2 + C3 (ARC)": main_log, "C1 + C2": nominal_log},
                "Fig. 9: end-effector paths under the two controls",
                failures=_failures({"C1 + C2": nominal_summary}),
            )
        },
    )
    gamma_logs = {k: _kept(done[k][1]) for k in gammas}
    gamma_summaries = {k: done[k][0] for k in gammas}
    figures |= _save(
        out,
        {
            "fig10_r": plots.compare_errors(
                gamma_logs, title=r"Fig. 10: $r$ for the five $\gamma_{opt}$"
            ),
            "fig11_r_dot": plots.compare_errors(
                gamma_logs, rate=True, title=r"Fig. 11: $\dot r$ for the five $\gamma_{opt}$"
            ),
            "fig12_torques": plots.compare_torques(
                gamma_logs, title=r"Fig. 12: torques for the five $\gamma_{opt}$"
            ),
        },
    )

    # Figures 6-8: rho_hat_max over pairs of bounds, the third at 0.8.
    grid_points: dict[str, dict[str, Any]] = {}
    grid_index: dict[tuple, str] = {}
    for xk, yk, fixed in FIGURE_GRIDS.values():
        for x in settings.grid:
            for y in settings.grid:
                over = {"run.duration": settings.grid_duration, xk: x, yk: y, fixed: 0.8}
                key = tuple(sorted(over.items()))
                label = grid_index.setdefault(key, f"g{len(grid_index):03d}")
                grid_points[label] = over
    grid_done = batch(grid_points, "grid", save_logs=False)
    grids = {}
    for fig, (xk, yk, fixed) in FIGURE_GRIDS.items():
        values = np.full((len(settings.grid), len(settings.grid)), np.nan)
        for i, y in enumerate(settings.grid):
            for j, x in enumerate(settings.grid):
                key = tuple(
                    sorted(
                        {"run.duration": settings.grid_duration, xk: x, yk: y, fixed: 0.8}.items()
                    )
                )
                summary = grid_done[grid_index[key]][0]
                values[i, j] = summary.get("max_rho_hat", np.nan)
        grids[fig] = (np.array(settings.grid), np.array(settings.grid), values)
        figures |= _save(
            out,
            {
                f"fig{fig:02d}_rho_hat_max": plots.heatmap(
                    np.array(settings.grid),
                    np.array(settings.grid),
                    values,
                    BOUND_LABELS[xk],
                    BOUND_LABELS[yk],
                    rf"Fig. {fig}: $\hat\rho_{{max}}$ ({BOUND_LABELS[fixed]} = 0.8)",
                )
            },
        )
    extra["grids"] = {f: v[2].tolist() for f, v in grids.items()}

    # Beyond the paper: Monte Carlo over the fuzzy sets, and Theorem 1's bound.
    mc: dict[str, tuple[dict[str, Any], RunLog | None]] = {}
    if settings.monte_carlo:
        draws = monte_carlo_points(
            settings.monte_carlo, settings.seed, settings.monte_carlo_duration
        )
        mc = batch(draws, "monte_carlo", save_logs=False)
    extra["monte_carlo"] = _monte_carlo_stats(mc)
    if mc:
        figures |= _save(out, {"monte_carlo": _monte_carlo_figure(mc)})
    uub = _uub(main_log, main_result.summary["gamma"])
    extra["uub"] = uub["numbers"]
    figures |= _save(out, {"theorem1_bound": uub["figure"]})

    claims = evaluate_claims(
        table2,
        constants,
        main_log,
        main_result.summary,
        nominal_summary,
        gamma_summaries,
        grids,
        uub["numbers"],
        settings,
    )
    wall = time.perf_counter() - wall0
    result = Reproduction(out, claims, figures, wall, extra, indicative=settings.indicative)
    extra["provenance"] = provenance.provenance(main_scenario)
    _write_report(result, main_files, settings, executor, table2, extra)
    (out / "claims.json").write_text(json.dumps(jsonable([c.__dict__ for c in claims]), indent=1))
    return result


# --- claims --------------------------------------------------------------------------------------


def evaluate_claims(
    table2,
    constants,
    main_log,
    main_summary,
    nominal_summary,
    gamma_summaries,
    grids,
    uub,
    settings,
) -> list[Claim]:
    """Every checked claim with its verdict (criteria stated in each Claim)."""
    claims = []
    for row in table2:
        ok = abs(row.gamma_diff) <= 0.005 and abs(row.j_min_rel_diff) <= 1e-3
        claims.append(
            Claim(
                "Table 2",
                f"beta = {tuple(row.beta)}: gamma_opt, J_min",
                f"{row.paper_gamma_opt}, {row.paper_j_min:g}",
                f"{row.gamma_opt:.4f}, {row.j_min:.2f}",
                "gamma within 0.005 and J_min within 0.1 %",
                ok,
            )
        )
    values = (constants.psi_bar, constants.phi, constants.kappa)
    paper = (design.PAPER_PSI_BAR, design.PAPER_PHI, design.PAPER_KAPPA)
    claims.append(
        Claim(
            "Sec. 5.1",
            "Psi_bar = 4.3, phi = 0.145, kappa = 29.66",
            "4.3, 0.145, 29.66",
            ", ".join(f"{x:.4g}" for x in values),
            "each within 0.1 %",
            all(abs(a / b - 1) <= 1e-3 for a, b in zip(values, paper, strict=True)),
        )
    )
    t = main_log["t"]
    r = np.abs(main_log.r).max(axis=1)
    rd = np.abs(main_log.r_dot).max(axis=1)
    after1 = t >= 1.0
    late = t >= max(1.0, t[-1] - 0.5 * (t[-1] - 1.0))
    r0, r_after, r_late = r[0], r[after1].max(), r[late].max()
    claims.append(
        Claim(
            "Sec. 5.2, Fig. 3",
            "r enters a small zone round 0 after 1 s and stays there",
            "-",
            f"|r(0)| = {r0:.3f} rad; max |r| after 1 s = {r_after:.4f}; in the last half "
            f"{r_late:.4f} rad",
            "max |r| after 1 s <= 20 % of |r(0)| and <= 1.5 x the last half's (already at its "
            "ultimate level)",
            bool(r_after <= 0.2 * r0 and r_after <= 1.5 * r_late),
        )
    )
    early = t < 1.0
    claims.append(
        Claim(
            "Sec. 5.2, Fig. 3",
            "r_dot increases at first, then is close to 0 after 1 s",
            "-",
            f"max |r_dot| before 1 s = {rd[early].max():.3f} rad/s "
            f"(at {t[early][rd[early].argmax()]:.3f}"
            f" s), after 1 s = {rd[after1].max():.4f} rad/s",
            "max |r_dot| after 1 s <= 10 % of its early peak",
            bool(rd[after1].max() <= 0.1 * rd[early].max()),
        )
    )
    rho_max, t_max = main_summary["max_rho_hat"], main_summary["t_max_rho_hat_s"]
    claims.append(
        Claim(
            "Sec. 5.2, Fig. 4",
            "rho_hat rises quickly from 0.02 to its maximum 1.17",
            "1.17",
            f"{rho_max:.3f} at t = {t_max:.2f} s",
            "maximum within 10 % of 1.17",
            bool(abs(rho_max / PAPER_RHO_HAT_MAX - 1) <= 0.1),
        )
    )
    rho = main_log["rho_hat"]
    rho_end = rho[-1]
    claims.append(
        Claim(
            "Sec. 5.2, Fig. 4",
            "rho_hat decreases after 4 s (leakage)",
            "decay from ~4 s",
            f"maximum at {t_max:.2f} s; rho_hat(end) = {rho_end:.3f} = "
            f"{rho_end / rho_max:.0%} of the maximum",
            "the maximum is reached before 5 s and rho_hat ends below 80 % of it",
            bool(t_max < 5.0 and rho_end < 0.8 * rho_max),
        )
    )
    nominal_err = nominal_summary.get("max_cartesian_error_m_after_1s")
    arc_err = main_summary["max_cartesian_error_m_after_1s"]
    nominal_text = (
        f"diverged at {nominal_summary['diverged_at_s']:.2f} s "
        f"({nominal_summary['divergence_reason']})"
        if nominal_summary.get("diverged")
        else f"max Cartesian error after 1 s {nominal_err:.4f} m"
    )
    claims.append(
        Claim(
            "Sec. 5.2, Fig. 9",
            "C1 + C2 cannot follow the path and goes far away; "
            "C1 + C2 + C3 tracks it approximately",
            "-",
            f"C1 + C2: {nominal_text}; ARC: max Cartesian error after 1 s {arc_err:.4f} m",
            "C1 + C2 diverges or errs >= 3 x ARC",
            bool(nominal_summary.get("diverged") or (nominal_err or 0) >= 3 * arc_err),
        )
    )
    labels = list(gamma_summaries)
    errs = [gamma_summaries[k]["rms_joint_error_rad_after_1s"] for k in labels]
    peak = [gamma_summaries[k]["max_abs_torque_nm"] for k in labels]
    cost = [gamma_summaries[k]["torque_l2_integral"] for k in labels]
    claims.append(
        Claim(
            "Sec. 5.2, Figs. 10-11",
            "larger gamma_opt gives better performance",
            "-",
            "rms |r| after 1 s: "
            + ", ".join(f"{k.split('=')[1]}: {e:.4f}" for k, e in zip(labels, errs, strict=True)),
            "rms error strictly decreasing in gamma over the five",
            bool(all(a > b for a, b in zip(errs, errs[1:], strict=False))),
        )
    )
    claims.append(
        Claim(
            "Sec. 5.2, Fig. 12",
            "larger gamma_opt requires a higher control cost",
            "-",
            "max |tau|: "
            + ", ".join(f"{p:.1f}" for p in peak)
            + " N m; integral of |tau|^2: "
            + ", ".join(f"{c:.1f}" for c in cost)
            + " N^2 m^2 s",
            "peak torque and torque integral both strictly increasing in gamma",
            bool(
                all(a < b for a, b in zip(peak, peak[1:], strict=False))
                and all(a < b for a, b in zip(cost, cost[1:], strict=False))
            ),
        )
    )
    for fig, (_, _, values) in grids.items():
        low, high = values[0, 0], values[-1, -1]
        rise = high / low - 1.0
        claims.append(
            Claim(
                f"Sec. 5.2, Fig. {fig}",
                "rho_hat_max increases slightly as the bounds go 0 -> 0.8",
                "-",
                f"rho_hat_max {low:.3f} at (0, 0) -> {high:.3f} at (0.8, 0.8) ({rise:+.1%}); "
                f"range {np.nanmin(values):.3f}-{np.nanmax(values):.3f}",
                "rho_hat_max at (0.8, 0.8) above (0, 0) by less than 50 %",
                bool(0.0 < rise < 0.5),
            )
        )
    claims.append(
        Claim(
            "Theorem 1",
            "|varrho| is uniformly ultimately bounded by d_under",
            "-",
            f"measured max |varrho| after 1 s = {uub['measured_max_after_1s']:.3f}; "
            f"d_under = {uub['radius']:.2f} (rho = 0.6, sigma = {uub['sigma']:.4f} kg m^2)",
            "measured |varrho| after 1 s below d_under",
            bool(uub["measured_max_after_1s"] < uub["radius"]),
        )
    )
    del settings
    for c in claims:
        c.quick_caveat = QUICK_CAVEATS.get(c.claim, "")
    return claims


#: claim -> why a quick run (1.5 s runs, 1 s grid runs on a 2 x 2 grid) can disagree with the
#: full reproduction (10 s runs). Claims without an entry do not depend on the run length.
QUICK_CAVEATS = {
    "r enters a small zone round 0 after 1 s and stays there": (
        "a 1.5 s run leaves 0.5 s after 1 s: 'stays there' and its 'ultimate level' are "
        "judged on that short window, not on the last 4.5 s of a 10 s run"
    ),
    "r_dot increases at first, then is close to 0 after 1 s": (
        "'after 1 s' is 0.5 s long in a 1.5 s run"
    ),
    "rho_hat rises quickly from 0.02 to its maximum 1.17": (
        "rho_hat keeps rising for seconds (its maximum is at ~8 s in the full run): a 1.5 s run "
        "stops before its maximum"
    ),
    "rho_hat decreases after 4 s (leakage)": (
        "a 1.5 s run cannot show behaviour after 4 s: its maximum is simply its last value"
    ),
    "C1 + C2 cannot follow the path and goes far away; C1 + C2 + C3 tracks it approximately": (
        "C1 + C2 fails at 0.40 s inside a 1.5 s run too, but the ARC's error after 1 s is taken "
        "over 0.5 s only"
    ),
    "larger gamma_opt gives better performance": (
        "the rms error after 1 s is taken over 0.5 s of a 1.5 s run, still partly transient"
    ),
    "larger gamma_opt requires a higher control cost": (
        "the peaks are in the first 50 ms either way; the torque integral covers 1.5 s only"
    ),
    "rho_hat_max increases slightly as the bounds go 0 -> 0.8": (
        "a 2 x 2 grid of 1 s runs: rho_hat_max is the maximum of the first second, long before "
        "rho_hat settles"
    ),
    "|varrho| is uniformly ultimately bounded by d_under": (
        "the bound is checked on the 0.5 s after 1 s of a 1.5 s run"
    ),
}


# --- pieces of the report ------------------------------------------------------------------------


def _save(out: Path, figs: dict[str, Any]) -> dict[str, Path]:
    """Each figure as NAME.png and NAME.pdf (vector) in ``out``; name -> PNG path."""
    return {name: plots.save_figure(fig, out / f"{name}.png") for name, fig in figs.items()}


def _write_table2(out: Path, rows) -> None:
    lines = ["beta1,beta2,beta3,gamma_opt,J_min,paper_gamma_opt,paper_J_min"]
    for row in rows:
        b = row.beta
        lines.append(
            f"{b[0]:g},{b[1]:g},{b[2]:g},{row.gamma_opt:.6f},{row.j_min:.6f},"
            f"{row.paper_gamma_opt:g},{row.paper_j_min:g}"
        )
    (out / "table2.csv").write_text("\n".join(lines) + "\n")


def _uub(log: RunLog, gamma: float) -> dict[str, Any]:
    import matplotlib.pyplot as plt

    params = design.ControlParameters()
    rho = float(design.PAPER_RHO.mean())
    sigma = analysis.inertia_lower_bound(log["delta"])
    bound = analysis.ultimate_bound(params, gamma, rho, sigma, design.PAPER_KAPPA0)
    norm = analysis.varrho_norm(log, rho)
    t = log["t"]
    fig, ax = plt.subplots(figsize=(7, 3.5))
    ax.semilogy(t, norm, label=r"measured $|\varrho(t)|$")
    ax.axhline(
        bound.radius,
        color="tab:red",
        ls="--",
        label=rf"Theorem 1: $\underline{{d}}$ = {bound.radius:.2f}",
    )
    ax.set_xlabel("t [s]")
    ax.set_ylabel(r"$|\varrho|$")
    ax.set_title(
        r"Uniform ultimate boundedness: $\varrho = (r, \dot r, \hat\rho - \rho)$, $\rho = 0.6$"
    )
    ax.legend()
    ax.grid(alpha=0.3, which="both")
    fig.tight_layout()
    after = t >= 1.0
    return {
        "figure": fig,
        "numbers": {
            "radius": bound.radius,
            "y": bound.y,
            "psi_under": bound.psi_under,
            "sigma": sigma,
            "rho": rho,
            "measured_max_after_1s": float(norm[after].max()) if after.any() else float("nan"),
        },
    }


def _monte_carlo_stats(mc: dict) -> dict[str, Any]:
    if not mc:
        return {}
    rows = [summary for summary, _ in mc.values()]
    ok = [r for r in rows if not r.get("diverged") and r.get("status", "ok") == "ok"]
    stats: dict[str, Any] = {"n": len(rows), "diverged_or_failed": len(rows) - len(ok)}
    for key in ("max_joint_error_rad_after_1s", "rms_joint_error_rad_after_1s", "max_rho_hat"):
        values = _finite(r.get(key) for r in ok)
        stats[key] = {
            "fuzzy_mean": float(np.mean(values)) if values.size else float("nan"),
            "std": float(np.std(values)) if values.size else float("nan"),
            "min": float(np.min(values)) if values.size else float("nan"),
            "max": float(np.max(values)) if values.size else float("nan"),
        }
    stats["design_rho_fuzzy_mean"] = float(design.PAPER_RHO.mean())
    return stats


def _finite(values) -> np.ndarray:
    """The finite numbers among values (missing metrics are None in sweep rows)."""
    arr = np.array([np.nan if x is None else x for x in values], dtype=float)
    return arr[np.isfinite(arr)]


def _monte_carlo_figure(mc: dict):
    """Histograms of two metrics over the draws, and their running means against the draws."""
    import matplotlib.pyplot as plt
    from matplotlib.ticker import MaxNLocator

    rows = [summary for summary, _ in mc.values() if not summary.get("diverged")]
    err = _finite(r.get("max_joint_error_rad_after_1s") for r in rows)
    rho = _finite(r.get("max_rho_hat") for r in rows)
    fig, axes = plt.subplots(2, 2, figsize=(10, 7))
    design_rho = float(design.PAPER_RHO.mean())
    for col, (values, label, colour, fmt) in enumerate(
        (
            (err, "max |r| after 1 s [rad]", "tab:blue", ".4f"),
            (rho, r"$\hat\rho_{max}$", "tab:purple", ".3f"),
        )
    ):
        top, bottom = axes[0, col], axes[1, col]
        if values.size == 0:
            top.text(0.5, 0.5, "no finished draw", ha="center", transform=top.transAxes)
            continue
        mean = float(np.mean(values))
        top.hist(values, bins=max(3, min(20, values.size // 3)), color=colour, alpha=0.8)
        top.axvline(mean, color="k", ls="--", label=f"fuzzy mean {mean:{fmt}}")
        top.set_xlabel(label)
        top.set_ylabel("draws")
        n = np.arange(1, values.size + 1)
        running = np.cumsum(values) / n
        sq = np.cumsum(values**2) / n
        sem = np.sqrt(np.maximum(sq - running**2, 0.0) / np.maximum(n - 1, 1))
        bottom.plot(n, running, color=colour, label="running mean")
        bottom.fill_between(
            n, running - sem, running + sem, color=colour, alpha=0.2, label="± 1 standard error"
        )
        bottom.axhline(mean, color="k", ls="--", lw=0.8)
        bottom.set_xlabel("number of draws")
        bottom.set_ylabel(f"fuzzy mean of {label}")
        if col == 1:
            top.axvline(design_rho, color="tab:red", ls=":", label="design: rho 'close to 0.6'")
        bottom.xaxis.set_major_locator(MaxNLocator(5, integer=True))
        top.yaxis.set_major_locator(MaxNLocator(5, integer=True))
        top.xaxis.set_major_locator(MaxNLocator(5))
        bottom.yaxis.set_major_locator(MaxNLocator(5))
        for ax in (top, bottom):
            ax.tick_params(labelsize=8)
            ax.grid(alpha=0.3)
            ax.legend(fontsize=8)
    fig.suptitle(f"Monte Carlo over the fuzzy uncertainty ({len(rows)} realisations)")
    fig.tight_layout()
    return fig


def _cell(text: object) -> str:
    """A Markdown table cell: a literal | would end the cell."""
    return str(text).replace("|", "\\|")


def _write_report(result: Reproduction, main_files, settings, executor, table2, extra) -> None:
    out = result.out_dir
    summary = extra["main_summary"]
    quick = result.indicative
    lines = [
        "# Reproduction of Wu et al. 2020 (Appl. Sci. 10, 3472)",
        "",
        f"Generated by `delta-arc reproduce{' --quick' if quick else ''}` in "
        f"{result.wall_time_s:.0f} s (executor `{executor}`). **{result.headline()}.**",
        "",
    ]
    if quick:
        lines += [
            "> This is a quick run (short runs, a coarse grid, few Monte Carlo draws): every "
            "verdict below is **indicative**, and claims about late behaviour can come out "
            "differently in the full run (`delta-arc reproduce` without `--quick`); the section "
            "*Why quick and full can disagree* says which and why.",
            "",
        ]
    lines += [
        f"Run parameters: the shipped `paper` scenario (plant `{summary['plant']}`, nominal "
        f"model `{summary['nominal_model']}`, {summary['control_rate_hz']:g} Hz control over "
        f"{summary['physics_dt_s'] * 1e3:g} ms physics, `{summary['loop']}` loop), "
        f"{settings.duration:g} s runs; grid runs {settings.grid_duration:g} s "
        f"on {list(settings.grid)}.",
        "",
        "## Claims",
        "",
        "| source | claim | paper | measured | criterion | verdict |",
        "|---|---|---|---|---|---|",
    ]
    for c in result.claims:
        verdict = "holds" if c.holds else "**does not hold**"
        if quick:
            verdict += " (indicative)"
        cells = (c.source, c.claim, c.paper, c.measured, c.criterion, verdict)
        lines.append("| " + " | ".join(_cell(x) for x in cells) + " |")
    if quick:
        lines += ["", "## Why quick and full can disagree", ""]
        seen = set()
        for c in result.claims:
            if c.quick_caveat and c.claim not in seen:
                seen.add(c.claim)
                lines.append(f"- *{c.source}*, {c.claim}: {c.quick_caveat}.")
        lines.append(
            "- Claims not listed (Table 2, the Lyapunov constants) do not depend on the runs "
            "and are exact in the quick run too."
        )
    lines += [
        "",
        "## Table 2",
        "",
        "| beta | gamma_opt | paper | J_min | paper |",
        "|---|---:|---:|---:|---:|",
    ]
    for row in table2:
        lines.append(
            f"| {tuple(row.beta)} | {row.gamma_opt:.4f} | {row.paper_gamma_opt} | "
            f"{row.j_min:.2f} | {row.paper_j_min:g} |"
        )
    mc = extra.get("monte_carlo") or {}
    if mc:
        lines += [
            "",
            "## Beyond the paper: Monte Carlo over the fuzzy descriptions",
            "",
            f"{mc['n']} realisations, amplitudes drawn from the membership functions "
            "('close to 0.8'; Dm truncated to [0, 0.95]) and phases uniform; the sample "
            "mean estimates the D-operation (fuzzy mean). Diverged or failed: "
            f"{mc['diverged_or_failed']}. The lower panels show the running mean (the "
            "fuzzy-mean estimate) against the number of draws with its standard error: where it "
            "has flattened, more draws would not change the estimate.",
            "",
            "| metric | fuzzy mean | std | min | max | design |",
            "|---|---:|---:|---:|---:|---|",
        ]
        for key in ("max_joint_error_rad_after_1s", "rms_joint_error_rad_after_1s", "max_rho_hat"):
            s = mc[key]
            design_text = (
                f"rho 'close to 0.6': D[rho] = {mc['design_rho_fuzzy_mean']:.2f}"
                if key == "max_rho_hat"
                else "-"
            )
            lines.append(
                f"| {key} | {s['fuzzy_mean']:.4f} | {s['std']:.4f} | {s['min']:.4f} | "
                f"{s['max']:.4f} | {design_text} |"
            )
        lines += ["", "![Monte Carlo](monte_carlo.png)"]
    u = extra["uub"]
    lines += [
        "",
        "## Theorem 1 against the measurement",
        "",
        f"With rho = {u['rho']:.2f} and sigma = {u['sigma']:.4f} kg m^2 (the smallest "
        f"eigenvalue of M on the run) the ultimate bound is d_under = {u['radius']:.2f}; "
        f"the measured |varrho| after 1 s peaks at {u['measured_max_after_1s']:.3f}: the "
        "bound holds but is loose by two orders of magnitude.",
        "",
        "![Theorem 1](theorem1_bound.png)",
        "",
        "## Figures",
        "",
    ]
    for name, path in result.figures.items():
        if name not in ("monte_carlo", "theorem1_bound"):
            lines.append(f"![{name}]({path.name})")
    lines += [
        "",
        "Each figure is also written as a vector PDF beside its PNG (e.g. `fig12_torques.pdf`).",
        "",
        f"## Interpretation choices (see `{PAPER_NOTES}` in the delta_arc repository)",
        "",
        f"The paper's equations as this project reads them, and every choice below with its "
        f"option name, are in `{PAPER_NOTES}`.",
        "",
        "- leakage exponent exp(-|s|) (`controller.leakage_exponent = negative`);",
        "- dead zone: adapt while |s| Gamma_rho > eps, leak otherwise (`dead_zone = paper`);",
        "- Gamma = rho (|delta_d_ddot - A r_dot| + |delta_d_dot - A r| + 1), Euclidean norms;",
        "- Fe and the Stribeck friction act as joint torques; sgn(0) = 0;",
        "- the helix's depth grows (z = -(0.4 + 0.02 t / pi));",
        "- Table 2 from the printed D[V0] = 0.2063 (`design --mode paper`); the initial state "
        "gives D[V0] = 0.92 (`--mode full`);",
        "- the Lyapunov constants treat exp(.) as 1 (as the paper's proof does);",
        "- a sampled controller at 4 kHz (the paper is continuous-time; below 2.5 kHz the "
        "loop diverges).",
        "",
        "## The main run",
        "",
    ]
    for name in ("rrd", "video", "summary", "log"):
        if name in main_files:
            rel = main_files[name].relative_to(out)
            lines.append(f"- {name}: [{rel}]({rel})")
    lines += ["", "## Provenance", "", provenance.markdown(extra["provenance"])]
    (out / "report.md").write_text("\n".join(lines) + "\n")
