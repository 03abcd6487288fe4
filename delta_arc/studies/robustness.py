"""Robustness margins: the delay, noise, encoder and loop rate each controller still tracks with.

For each controller (the ARC at the five Table 2 gammas, C1 + C2, PD and the sliding-mode
example) the study first runs the paper scenario with ideal sensing, then bisects, one effect at
a time with every other stage ideal, on the largest

- ``sensing.delay_ticks`` (whole control periods) at each control rate of
  ``delay_rates_hz`` (4, 4.44, 5 and 8 kHz), reported in milliseconds: a delay margin holds at
  the rate it was measured (one tick is 1 / rate), so each rate gets its own search, its own
  ideal run and its own bound,
- ``sensing.angle_noise_std`` (white angle noise [rad], on a log grid),

and the smallest

- ``sensing.encoder_counts_per_rev`` (2^bits, with finite-difference rates),
- ``run.control_rate_hz`` (physics rate / k) with realistic sensing: a 17-bit encoder,
  finite-difference rates and one tick of delay,

with which it still **tracks**: the run does not diverge (the runner's tests: torque, joint
speed, loop closure, workspace) and its largest joint error after 1 s is at most
``error_factor`` x its ideal value + ``error_floor``. Bisection assumes that tracking is monotone
in each effect; with fewer steps than the grid needs, a margin is the best value proven (a lower
bound, flagged ``exact = false``). Every run goes through `delta_arc.studies.sweep.run_point`, the
sweeps' worker function, on the serial, process or Dask executor; the searches advance together,
one round of runs per bisection step. Outputs: ``margins.json``, ``report.md``, and the figures
``margin_vs_gamma`` and ``error_vs_noise`` (PNG + PDF).
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from delta_arc.errors import ConfigError, InputFileError, OutputError
from delta_arc.sim import scenario as sc
from delta_arc.studies import sweep

#: The gammas of Table 2 (the optimal design for the five betas).
GAMMAS = (1.87, 3.51, 6.78, 12.54, 27.14)
EXECUTORS = ("serial", "process", "dask")
#: The realistic sensing of the control-rate search.
REALISTIC_ENCODER_BITS = 17
REALISTIC_DELAY_TICKS = 1
EFFECTS = ("delay", "noise", "encoder", "rate")


@dataclass(frozen=True)
class RobustnessSettings:
    """How thorough the study is.

    Attributes:
        duration: Simulated time of each run [s] (> 1: the criterion looks after 1 s).
        steps: Bisection steps per search at most (each a round of runs).
        error_factor: A run tracks if its max joint error after 1 s <= factor x ideal + floor.
        error_floor: The absolute part of that bound [rad].
        max_delay_ticks: The largest delay searched [ticks at the scenario's 4 kHz]; the same
            time at the other rates (twice the ticks at 8 kHz).
        delay_rates_hz: The control rates the delay margin is measured at [Hz]; the physics
            step at each is the largest whole fraction of the period not above the scenario's.
        noise_grid: Angle noise levels searched, increasing [rad].
        encoder_bits: Encoder resolutions searched, finest first [bits per revolution].
        max_substeps: The slowest loop searched: physics rate / max_substeps.
        noise_curve: Noise levels of the error-vs-noise figure [rad] (besides 0).
    """

    duration: float = 3.0
    steps: int = 8
    error_factor: float = 2.0
    error_floor: float = 0.005
    max_delay_ticks: int = 64
    delay_rates_hz: tuple[float, ...] = (4000.0, 40000.0 / 9, 5000.0, 8000.0)
    noise_grid: tuple[float, ...] = tuple(10 ** (k / 4) for k in range(-28, -3))
    encoder_bits: tuple[int, ...] = tuple(range(24, 5, -1))
    max_substeps: int = 64
    noise_curve: tuple[float, ...] = (1e-6, 1e-5, 1e-4, 1e-3, 1e-2)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.duration) and self.duration > 1.0):
            raise ConfigError("duration", self.duration, "> 1 s (errors count after 1 s)")
        if self.steps < 1:
            raise ConfigError("steps", self.steps, ">= 1")
        rates = self.delay_rates_hz
        if not rates or not all(math.isfinite(r) and r > 0 for r in rates):
            raise ConfigError("delay_rates_hz", rates, "one or more control rates > 0 [Hz]")

    @classmethod
    def quick(cls) -> RobustnessSettings:
        """Short runs and coarse grids that four bisection steps close (well under a minute)."""
        return cls(
            duration=1.25,
            steps=4,
            max_delay_ticks=8,
            delay_rates_hz=(4000.0, 8000.0),
            noise_grid=tuple(10 ** (k / 2) for k in range(-14, -1)),
            encoder_bits=tuple(range(22, 7, -2)),
            max_substeps=16,
            noise_curve=(1e-5, 1e-3),
        )


@dataclass(frozen=True)
class ControllerCase:
    """One controller of the study: a label, its scenario overrides, its gamma (or nan)."""

    label: str
    overrides: dict[str, Any]
    gamma: float = math.nan


def default_cases(sliding_mode: str | Path | None = None) -> list[ControllerCase]:
    """ARC at the five gammas, C1 + C2, PD and the sliding-mode example.

    Args:
        sliding_mode: The example's file (default: examples/sliding_mode.py of the repository).

    Raises:
        InputFileError: If the sliding-mode file is not there.
    """
    path = Path(sliding_mode) if sliding_mode else _repository_example()
    path = path.expanduser().resolve()
    if not path.is_file():
        raise InputFileError(
            path, "no such sliding-mode controller file", "pass `sliding_mode=PATH/sliding_mode.py`"
        )
    cases = [
        ControllerCase(f"ARC gamma={g:g}", {"controller.kind": "arc", "controller.gamma": g}, g)
        for g in GAMMAS
    ]
    cases += [
        ControllerCase("C1 + C2", {"controller.kind": "nominal"}),
        ControllerCase("PD", {"controller.kind": "pd"}),
        ControllerCase("sliding mode", {"controller.kind": f"{path}:SlidingMode"}),
    ]
    return cases


def _repository_example() -> Path:
    return Path(__file__).resolve().parents[2] / "examples" / "sliding_mode.py"


# --- bisection -----------------------------------------------------------------------------------


@dataclass
class _Search:
    """The largest index of ``grid`` (ordered easy to hard) that still tracks."""

    case: int
    effect: str
    grid: tuple[Any, ...]
    steps: int
    rate_hz: float = math.nan  # the control rate of a delay search (nan: the scenario's)
    lo: int = -1  # tracks (-1: nothing proven)
    hi: int = -1  # fails (len(grid): nothing proven)
    tried: list[tuple[Any, bool, float]] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.hi = len(self.grid)

    def next(self) -> int | None:
        if self.hi - self.lo <= 1 or len(self.tried) >= self.steps:
            return None
        return (self.lo + self.hi) // 2

    def update(self, index: int, ok: bool, error: float) -> None:
        self.tried.append((self.grid[index], ok, error))
        if ok:
            self.lo = index
        else:
            self.hi = index

    @property
    def exact(self) -> bool:
        """Closed inside the grid (a margin at the grid's far end is only a bound)."""
        return self.hi - self.lo <= 1 and self.lo < len(self.grid) - 1


def _effect_grid(effect: str, s: RobustnessSettings, ticks_per_base_tick: float = 1.0):
    if effect == "delay":  # the same longest delay in time at every rate
        return tuple(range(1, max(1, round(s.max_delay_ticks * ticks_per_base_tick)) + 1))
    if effect == "noise":
        return s.noise_grid
    if effect == "encoder":
        return s.encoder_bits
    return tuple(range(1, s.max_substeps + 1))


def rate_overrides(control_rate_hz: float, physics_rate_hz: float) -> dict[str, Any]:
    """The control rate and a physics step that divides its period into whole steps.

    The step is the period over k, the fewest whole steps that keep it at or below the
    scenario's (``1 / physics_rate_hz``): 4 kHz over 8 kHz physics keeps 0.125 ms, 5 kHz takes
    0.1 ms.
    """
    k = max(1, math.ceil(physics_rate_hz / control_rate_hz - 1e-9))
    return {"run.control_rate_hz": control_rate_hz, "run.physics_dt": 1.0 / (control_rate_hz * k)}


def _effect_overrides(
    effect: str, value: Any, physics_rate_hz: float, rate_hz: float = math.nan
) -> dict[str, Any]:
    if effect == "delay":
        at_rate = rate_overrides(rate_hz, physics_rate_hz) if math.isfinite(rate_hz) else {}
        return {**at_rate, "sensing.delay_ticks": int(value)}
    if effect == "noise":
        return {"sensing.angle_noise_std": float(value)}
    if effect == "encoder":
        return {
            "sensing.encoder_counts_per_rev": 2 ** int(value),
            "sensing.velocity": "finite_difference",
        }
    return {
        "run.control_rate_hz": physics_rate_hz / int(value),
        "sensing.encoder_counts_per_rev": 2**REALISTIC_ENCODER_BITS,
        "sensing.velocity": "finite_difference",
        "sensing.delay_ticks": REALISTIC_DELAY_TICKS,
    }


# --- executors -----------------------------------------------------------------------------------


class _Pool:
    """Runs lists of scenarios through `sweep.run_point`: serial, a process pool or Dask."""

    def __init__(self, executor: str, dask: str | None, workers: int | None) -> None:
        if executor not in EXECUTORS:
            from delta_arc.errors import UnknownNameError

            raise UnknownNameError("executor", executor, EXECUTORS)
        if dask is not None and executor != "dask":
            raise ConfigError("dask", dask, "no address unless executor='dask'")
        self.executor = executor
        workers = workers or sweep.default_workers()
        self._pool = self._client = self._cluster = None
        if executor == "process":
            import multiprocessing
            from concurrent.futures import ProcessPoolExecutor

            self._pool = ProcessPoolExecutor(
                max_workers=workers,
                mp_context=multiprocessing.get_context("spawn"),
                initializer=sweep._init_worker,
                initargs=(os.getpid(),),
            )
        elif executor == "dask":
            self._cluster, self._client = sweep.dask_client(dask, workers)

    def map(self, scenarios: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
        if not scenarios:
            return []
        futures: list[Any]
        if self._pool is not None:
            futures = [self._pool.submit(sweep.run_point, s) for s in scenarios]
        elif self._client is not None:
            futures = self._client.map(sweep.run_point, list(scenarios), pure=False)
        else:
            return [sweep.run_point(s) for s in scenarios]
        return [self._outcome(f) for f in futures]

    @staticmethod
    def _outcome(future) -> dict[str, Any]:
        try:
            return future.result()
        except Exception as exc:  # a worker died: the point fails, the study goes on
            return sweep._failure(exc)

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(cancel_futures=True)
        if self._client is not None:
            self._client.close()
        if self._cluster is not None:
            self._cluster.close()


# --- the study -----------------------------------------------------------------------------------


@dataclass
class RobustnessResult:
    """What the study found.

    Attributes:
        out_dir: Where it wrote report.md, margins.json and the figures.
        margins: One dict per controller (see margins.json).
        wall_time_s: Wall time of the study [s].
        runs: Simulations run.
    """

    out_dir: Path
    margins: list[dict[str, Any]]
    wall_time_s: float
    runs: int


def _max_error(outcome: dict[str, Any]) -> float:
    summary = outcome.get("summary") or {}
    if outcome.get("status") != "ok" or summary.get("diverged"):
        return math.inf
    value = summary.get("max_joint_error_rad_after_1s")
    return float(value) if value is not None and math.isfinite(value) else math.inf


def _rms_error(outcome: dict[str, Any]) -> float:
    summary = outcome.get("summary") or {}
    value = summary.get("rms_joint_error_rad_after_1s")
    if outcome.get("status") != "ok" or value is None:
        return math.nan
    return float(value)


def robustness(
    out: str | Path,
    settings: RobustnessSettings | None = None,
    *,
    executor: str = "process",
    dask: str | None = None,
    max_workers: int | None = None,
    cases: Sequence[ControllerCase] | None = None,
    sliding_mode: str | Path | None = None,
    log: Callable[[str], None] | None = None,
) -> RobustnessResult:
    """Runs the study and writes its report, margins and figures into ``out``.

    Args:
        out: Output directory (created).
        settings: Thoroughness (default: the full study; `RobustnessSettings.quick`).
        executor: ``"serial"``, ``"process"`` or ``"dask"``.
        dask: With the dask executor: ``"local"`` (default) or a scheduler's address.
        max_workers: Workers of the process pool or local cluster (default: the cores).
        cases: The controllers (default: `default_cases`).
        sliding_mode: The sliding-mode example's file (for the default cases).
        log: Called with a line of progress per round.

    Returns:
        The result.

    Raises:
        OutputError: If ``out`` cannot be written.
    """
    settings = settings or RobustnessSettings()
    cases = list(cases) if cases is not None else default_cases(sliding_mode)
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise OutputError(out, "is a file, not a directory", "choose a directory for `out_dir`")
    base = sc.load("paper").with_overrides({"run.duration": settings.duration})
    physics_rate = 1.0 / base.run.physics_dt
    base_rate = base.run.control_rate_hz
    delay_rates = tuple(dict.fromkeys(float(r) for r in settings.delay_rates_hz))
    for rate in delay_rates:  # refused before any run: a rate the scenario cannot take
        base.with_overrides(rate_overrides(rate, physics_rate)).run.substeps()
    t0 = time.perf_counter()
    say = log or (lambda _line: None)

    def scenario(case: ControllerCase, extra: dict[str, Any]) -> dict[str, Any]:
        return base.with_overrides({**case.overrides, **extra}).to_dict()

    pool = _Pool(executor, dask, max_workers)
    runs = 0
    try:
        # Round 0: every controller's ideal run and its error-vs-noise curve.
        levels = (0.0, *settings.noise_curve)
        todo = [
            (i, level, scenario(c, {"sensing.angle_noise_std": level}))
            for i, c in enumerate(cases)
            for level in levels
        ]
        # ... and its ideal run at every other rate the delay is measured at.
        at_rates = [
            (i, rate, scenario(c, rate_overrides(rate, physics_rate)))
            for i, c in enumerate(cases)
            for rate in delay_rates
            if rate != base_rate
        ]
        outcomes = pool.map([t[2] for t in todo] + [t[2] for t in at_rates])
        runs += len(todo) + len(at_rates)
        curve: dict[int, list[tuple[float, float, float]]] = {i: [] for i in range(len(cases))}
        for (i, level, _), outcome in zip(todo, outcomes[: len(todo)], strict=True):
            curve[i].append((level, _rms_error(outcome), _max_error(outcome)))
        ideal = {i: curve[i][0][2] for i in curve}
        ideal_at = {(i, base_rate): e for i, e in ideal.items()}
        for (i, rate, _), outcome in zip(at_rates, outcomes[len(todo) :], strict=True):
            ideal_at[i, rate] = _max_error(outcome)
        threshold_at = {
            key: settings.error_factor * e + settings.error_floor if math.isfinite(e) else math.nan
            for key, e in ideal_at.items()
        }
        threshold = {i: threshold_at[i, base_rate] for i in ideal}
        say(f"ideal runs and noise curves: {runs} runs, {time.perf_counter() - t0:.1f} s")
        searches = [
            _Search(i, effect, _effect_grid(effect, settings), settings.steps)
            for i in range(len(cases))
            if math.isfinite(ideal[i])
            for effect in EFFECTS
            if effect != "delay"
        ]
        searches += [  # one delay search per rate, against the ideal run at that rate
            _Search(i, "delay", _effect_grid("delay", settings, rate / base_rate),
                    settings.steps, rate_hz=rate)
            for i in range(len(cases))
            if math.isfinite(ideal[i])
            for rate in delay_rates
            if math.isfinite(ideal_at[i, rate])
        ]  # fmt: skip
        step = 0
        while True:
            probes = [(s, k) for s in searches if (k := s.next()) is not None]
            if not probes:
                break
            step += 1
            outcomes = pool.map(
                [
                    scenario(
                        cases[s.case],
                        _effect_overrides(s.effect, s.grid[k], physics_rate, s.rate_hz),
                    )
                    for s, k in probes
                ]
            )
            runs += len(probes)
            for (s, k), outcome in zip(probes, outcomes, strict=True):
                error = _max_error(outcome)
                bound = (
                    threshold_at[s.case, s.rate_hz] if s.effect == "delay" else threshold[s.case]
                )
                s.update(k, error <= bound, error)
            say(f"bisection step {step}: {len(probes)} runs, {time.perf_counter() - t0:.1f} s")
    finally:
        pool.close()

    margins = [
        _margins(i, c, ideal[i], threshold[i], curve[i], searches, physics_rate, base)
        for i, c in enumerate(cases)
    ]
    for i, m in enumerate(margins):
        m["ideal_max_error_rad_after_1s_by_rate"] = [
            {"control_rate_hz": rate, "max_error_rad_after_1s": ideal_at[i, rate]}
            for rate in delay_rates
        ]
        if m["margins"]:
            m["margins"]["delay"] = _delay_margins(i, searches, delay_rates, base_rate)
    wall = time.perf_counter() - t0
    out.mkdir(parents=True, exist_ok=True)
    document = {
        "criterion": criterion_text(settings),
        "settings": dataclasses.asdict(settings),
        "executor": executor,
        "runs": runs,
        "wall_time_s": wall,
        "controllers": margins,
    }
    (out / "margins.json").write_text(json.dumps(document, indent=1, default=_plain) + "\n")
    figures = _figures(out, margins)
    (out / "report.md").write_text(_report(settings, margins, figures, wall, runs, executor))
    return RobustnessResult(out, margins, wall, runs)


def criterion_text(settings: RobustnessSettings) -> str:
    """The tracking criterion in words."""
    return (
        f"a {settings.duration:g} s run of the paper scenario (helix, uncertainty on) tracks if it "
        "does not diverge (torque > run.max_torque, joint speed, loop closure, workspace) and "
        f"its largest joint error max|r| after 1 s is at most {settings.error_factor:g} x the "
        f"controller's own ideal-sensing value + {settings.error_floor:g} rad"
    )


def _margins(i, case, ideal, threshold, curve, searches, physics_rate, base) -> dict[str, Any]:
    base_rate = base.run.control_rate_hz
    found = {
        s.effect: s
        for s in searches
        if s.case == i and (s.effect != "delay" or s.rate_hz == base_rate)
    }
    entry: dict[str, Any] = {
        "controller": case.label,
        "kind": case.overrides["controller.kind"],
        "gamma": case.gamma,
        "ideal_max_error_rad_after_1s": ideal,
        "threshold_rad": threshold,
        "noise_curve": [
            {"angle_noise_std_rad": lv, "rms_error_rad_after_1s": rms, "max_error_rad_after_1s": e}
            for lv, rms, e in curve
        ],
        "tracks_ideally": math.isfinite(ideal),
    }
    margins: dict[str, Any] = {}
    exact: dict[str, bool] = {}
    if found:
        n, e, r = (found[k] for k in ("noise", "encoder", "rate"))
        d = found.get("delay")  # the scenario's rate (absent when it is not one searched)
        if d is not None:
            margins["delay_ticks"] = d.grid[d.lo] if d.lo >= 0 else 0
            margins["delay_ms"] = margins["delay_ticks"] * base.run.control_dt * 1e3
        margins["angle_noise_std_rad"] = n.grid[n.lo] if n.lo >= 0 else 0.0
        margins["encoder_bits"] = e.grid[e.lo] if e.lo >= 0 else None
        margins["encoder_counts_per_rev"] = 2 ** e.grid[e.lo] if e.lo >= 0 else None
        margins["lowest_control_rate_hz"] = physics_rate / r.grid[r.lo] if r.lo >= 0 else None
        exact = {k: s.exact for k, s in found.items()}
        entry["tried"] = {k: [list(t) for t in s.tried] for k, s in found.items()}
    entry["margins"] = margins
    entry["exact"] = exact
    return entry


def _delay_margins(
    i: int, searches: list[_Search], rates: Sequence[float], base_rate: float
) -> list[dict[str, Any]]:
    """The delay margin of case i at each rate: ticks, milliseconds, whether closed.

    ``ticks`` is None at a rate where the ideal run itself does not track.
    """
    by_rate = {s.rate_hz: s for s in searches if s.case == i and s.effect == "delay"}
    out = []
    for rate in rates:
        s = by_rate.get(rate)
        ticks = None if s is None else (s.grid[s.lo] if s.lo >= 0 else 0)
        out.append({
            "control_rate_hz": rate,
            "ticks": ticks,
            "ms": None if ticks is None else ticks * 1e3 / rate,
            "tick_ms": 1e3 / rate,
            "exact": s is not None and s.exact,
            "tried": [] if s is None else [list(t) for t in s.tried],
        })  # fmt: skip
    return out


def _plain(x: Any) -> Any:
    if isinstance(x, float) and not math.isfinite(x):
        return None
    raise TypeError(f"not JSON-serialisable: {type(x).__name__}")


# --- figures and report --------------------------------------------------------------------------


def _figures(out: Path, margins: list[dict[str, Any]]) -> dict[str, Path]:
    from delta_arc.outputs import plots

    plt = plots.plt
    arc = [m for m in margins if math.isfinite(m["gamma"]) and m["margins"]]
    others = [m for m in margins if not math.isfinite(m["gamma"]) and m["margins"]]
    panels = (
        ("delay", "largest delay [ms] (0: not one tick)\nwhole ticks at each rate", False),
        ("angle_noise_std_rad", "largest angle noise [rad]", True),
        ("encoder_bits", "coarsest encoder [bits/rev]", False),
        ("lowest_control_rate_hz", "lowest control rate [Hz]\n(17 bit, FD rates, 1 tick)", True),
    )
    fig, axes = plt.subplots(1, 4, figsize=(15, 3.8), constrained_layout=True)
    for ax, (key, label, log_y) in zip(axes, panels, strict=True):
        g = [m["gamma"] for m in arc]
        if key == "delay":  # one line per rate: a delay margin holds at its rate
            y = _delay_panel(ax, arc, others)
        else:
            y = [_nan(m["margins"].get(key)) for m in arc]
            ax.plot(g, y, "o-", color="tab:blue", label="ARC")
            for k, m in enumerate(others):
                value = _nan(m["margins"].get(key))
                if math.isfinite(value):
                    ax.axhline(value, ls="--", color=f"C{k + 1}", label=m["controller"])
        ax.set_xscale("log")
        ax.set_xlim(min(GAMMAS) / 1.3, max(GAMMAS) * 1.3)
        ax.set_xticks(GAMMAS, [f"{x:g}" for x in GAMMAS])
        ax.minorticks_off()
        if arc and not any(math.isfinite(v) for v in y):
            ax.text(0.5, 0.5, "ARC: none tracks", transform=ax.transAxes, ha="center")
        shown = [v for v in y if v > 0]
        if key != "delay":
            shown += [v for v in (_nan(m["margins"].get(key)) for m in others) if v > 0]
        if log_y and shown:  # a margin of 0 (nothing tolerated) stays off a log axis
            ax.set_yscale("log")
        ax.set_xlabel("gamma")
        ax.set_ylabel(label)
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize=8)  # the rates
    axes[1].legend(fontsize=8)  # the controllers
    fig.suptitle("Robustness margins vs the ARC's gamma (dashed: other controllers)")
    paths = {"margin_vs_gamma": plots.save_figure(fig, out / "margin_vs_gamma.png")}
    fig, ax = plt.subplots(figsize=(7, 4.5), constrained_layout=True)
    for k, m in enumerate(margins):
        pts = [
            (p["angle_noise_std_rad"], p["rms_error_rad_after_1s"])
            for p in m["noise_curve"]
            if p["angle_noise_std_rad"] > 0
        ]
        x = [p[0] for p in pts]
        y = [_nan(p[1]) for p in pts]
        ax.plot(x, y, "o-", color=f"C{k}", label=m["controller"])
    ax.set_xscale("log")
    if any(_nan(p["rms_error_rad_after_1s"]) > 0 for m in margins for p in m["noise_curve"]):
        ax.set_yscale("log")
    ax.set_xlabel("angle noise std [rad]")
    ax.set_ylabel("rms joint error after 1 s [rad] (missing: diverged)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("Tracking error vs sensor noise")
    paths["error_vs_noise"] = plots.save_figure(fig, out / "error_vs_noise.png")
    return paths


def _delay_panel(ax, arc: list[dict[str, Any]], others: list[dict[str, Any]]) -> list[float]:
    """The ARC's delay margins [ms] vs gamma, one line per rate; the others dashed at each rate.

    A symlog axis: the baselines' ~10 ms and the ARC's fractions of a millisecond (0: not one
    tick of that rate) in one panel.
    """
    from delta_arc.outputs import plots

    rates = _delay_rates(arc + others)
    blues = plots.plt.get_cmap("Blues")
    shown: list[float] = []
    for k, rate in enumerate(rates):
        y = [_nan(_delay_at(m, rate).get("ms")) for m in arc]
        shown += y
        shade = blues(0.45 + 0.55 * k / max(1, len(rates) - 1))
        ax.plot([m["gamma"] for m in arc], y, "o-", color=shade, label=f"ARC, {_khz(rate)}")
    top = max([v for v in shown if math.isfinite(v)], default=0.0)
    for k, m in enumerate(others):  # the colours of the other panels
        values = [_nan(_delay_at(m, rate).get("ms")) for rate in rates]
        for value in dict.fromkeys(v for v in values if math.isfinite(v)):
            ax.axhline(value, ls="--", lw=0.8, color=f"C{k + 1}")
            top = max(top, value)
    ax.set_yscale("symlog", linthresh=0.1)
    ax.set_ylim(0.0, 2.0 * top if top > 0 else 1.0)
    return shown


def _delay_rates(margins: list[dict[str, Any]]) -> list[float]:
    """The rates the delay margins were measured at (the first controller that has them)."""
    for m in margins:
        if m["margins"].get("delay"):
            return [d["control_rate_hz"] for d in m["margins"]["delay"]]
    return []


def _delay_at(m: dict[str, Any], rate: float) -> dict[str, Any]:
    """A controller's delay margin entry at ``rate`` ({} when it has none)."""
    return next((d for d in m["margins"].get("delay", []) if d["control_rate_hz"] == rate), {})


def _khz(rate: float) -> str:
    return f"{rate / 1e3:.3g} kHz"


def _delay_cell(entry: dict[str, Any]) -> str:
    """``0.25`` [ms]; ``< 0.25`` for no tick tolerated; ``none`` for no ideal run to compare."""
    if not entry or entry["ticks"] is None:
        return "none"
    if entry["ticks"] == 0:
        return f"< {entry['tick_ms']:.3g}"
    return f"{entry['ms']:.3g}" + ("" if entry["exact"] else " (>=)")


def _nan(x: Any) -> float:
    return float(x) if x is not None and math.isfinite(float(x)) else math.nan


def margins_table(margins: list[dict[str, Any]]) -> str:
    """The margins as a markdown table."""
    rates = _delay_rates(margins)
    lines = [
        "| controller | ideal max r after 1 s [rad] |"
        + "".join(f" delay at {_khz(r)} [ms] |" for r in rates)
        + " angle noise [rad] | encoder [bits] | lowest rate [Hz] |",
        "|---|---|" + "---|" * len(rates) + "---|---|---|",
    ]
    for m in margins:
        g = m["margins"]
        ex = m["exact"]

        def cell(key, fmt, effect, g=g, ex=ex):
            value = g.get(key)
            if not g:
                return "n/a"
            if value is None:
                return "none"
            mark = (
                "" if ex.get(effect, True) else " (>=)" if effect in ("delay", "noise") else " (<=)"
            )
            return f"{value:{fmt}}{mark}"

        ideal = m["ideal_max_error_rad_after_1s"]
        delays = "".join(f" {_delay_cell(_delay_at(m, r)) if g else 'n/a'} |" for r in rates)
        lines.append(
            f"| {m['controller']} | "
            f"{f'{ideal:.3g}' if math.isfinite(ideal) else 'diverges'} |{delays} "
            f"{cell('angle_noise_std_rad', '.2g', 'noise')} | "
            f"{cell('encoder_bits', 'd', 'encoder')} | "
            f"{cell('lowest_control_rate_hz', '.0f', 'rate')} |"
        )
    return "\n".join(lines) + "\n"


def _report(settings, margins, figures, wall, runs, executor) -> str:
    arc = [m for m in margins if math.isfinite(m["gamma"]) and m["margins"]]
    lines = [
        "# Robustness margins of the paper's controllers",
        "",
        f"{runs} runs, {wall:.1f} s wall time, executor `{executor}`"
        f"{' (quick)' if settings.steps < RobustnessSettings().steps else ''}.",
        "",
        "## Criterion",
        "",
        criterion_text(settings).capitalize() + ". Each effect is searched alone (every other "
        "stage ideal) by bisection, assuming tracking is monotone in it: delay up to "
        f"{settings.max_delay_ticks} ticks of the scenario's 4 kHz "
        f"({settings.max_delay_ticks * 0.25:g} ms) in whole ticks at each control rate of "
        + ", ".join(_khz(r) for r in settings.delay_rates_hz)
        + " (each against its own ideal run at that rate); angle noise "
        f"{settings.noise_grid[0]:.0e}..{settings.noise_grid[-1]:.0e} rad "
        f"({len(settings.noise_grid)} levels, log-spaced); encoder "
        f"{settings.encoder_bits[0]}..{settings.encoder_bits[-1]} bits with "
        "finite-difference rates; control rate physics rate / k, k = 1.."
        f"{settings.max_substeps}, with realistic sensing ({REALISTIC_ENCODER_BITS}-bit encoder, "
        f"finite-difference rates, {REALISTIC_DELAY_TICKS} tick of delay). At most "
        f"{settings.steps} steps per search; a margin marked (>=) or (<=) is only a bound: the "
        "steps ran out before the bisection closed, or the controller still tracks at the "
        "grid's end.",
        "",
        "## Margins",
        "",
        margins_table(margins),
        "",
        "Delays in milliseconds: '< 0.25' means not one tick of that rate (0.25 ms) tracks. "
        "'none': even the easiest value searched fails (the finest encoder; 8 kHz; for a delay, "
        "the ideal run at that rate). 'n/a': the controller does not track with ideal sensing, "
        "so it has no margin.",
        "",
        "![margins vs gamma](margin_vs_gamma.png)",
        "",
        "![error vs noise](error_vs_noise.png)",
        "",
        "## What they mean for the paper's claims",
        "",
    ]
    lines += _reading(arc, margins, settings)
    return "\n".join(lines) + "\n"


def _reading(
    arc: list[dict[str, Any]], margins: list[dict[str, Any]], settings: RobustnessSettings
) -> list[str]:
    out = []
    if arc:
        lo, hi = arc[0], arc[-1]
        e0, e1 = lo["ideal_max_error_rad_after_1s"], hi["ideal_max_error_rad_after_1s"]
        out.append(
            f"- With ideal sensing the paper's trade-off holds: raising gamma from {lo['gamma']:g} "
            f"to {hi['gamma']:g} cuts the largest error after 1 s from {e0:.3g} to {e1:.3g} rad."
        )
        rates = _delay_rates(arc)
        per_gamma = "; ".join(
            f"gamma {m['gamma']:g}: " + ", ".join(f"{_delay_cell(_delay_at(m, r))}" for r in rates)
            for m in arc
        )
        out.append(
            f"- Delay margins of the ARC [ms] at {', '.join(_khz(r) for r in rates)}: "
            f"{per_gamma}. A delay margin holds at the rate it was measured: one tick is "
            "1 / rate, so the margin is a time that a faster loop measures more finely, and a "
            "tick the loop tolerates at one rate it may not tolerate at another."
        )
        noise = [m["margins"]["angle_noise_std_rad"] for m in arc]
        out.append(
            "- Angle noise tolerated by the ARC across the gammas: "
            + ", ".join(f"{x:.2g}" for x in noise)
            + " rad (a 17-bit encoder's rounding is 1.4e-5 rad rms)."
        )
        fragile = [f"{m['gamma']:g}" for m in arc if m["margins"]["angle_noise_std_rad"] == 0]
        if fragile:
            out.append(
                f"- At gamma {', '.join(fragile)} even the smallest noise searched "
                f"({settings.noise_grid[0]:.0e} rad) diverges the loop: its ideal run survives "
                "only because nothing perturbs it, so its small ideal error is not a result a "
                "real robot would reproduce."
            )
        rates = [m["margins"]["lowest_control_rate_hz"] for m in arc]
        shown = ", ".join("none" if r is None else f"{r:.0f} Hz" for r in rates)
        out.append(
            f"- Lowest control rate with realistic sensing at the five Table 2 gammas: {shown} "
            "('none': not even at the fastest rate searched). What breaks it is the encoder "
            "read through the finite difference (its rate estimate moves in steps of "
            "2 pi / 2^17 x rate, 0.38 rad/s at 8 kHz), not the tick of delay; a smaller gamma "
            "than Table 2's tolerates it (scripts/robustness_cause.py)."
        )
    for m in margins:
        if not m["tracks_ideally"]:
            out.append(
                f"- {m['controller']} does not track even with ideal sensing (it diverges or "
                "leaves the workspace, the paper's figure 9): the robust and adaptive terms are "
                "what keeps the arms on the path."
            )
    others = [m for m in margins if not math.isfinite(m["gamma"]) and m["margins"]]
    for m in others:
        g = m["margins"]
        rate = g["lowest_control_rate_hz"]
        out.append(
            f"- {m['controller']} (baseline): delay margins "
            + ", ".join(
                f"{_delay_cell(_delay_at(m, r))} ms at {_khz(r)}" for r in _delay_rates([m])
            )
            + f", {g['angle_noise_std_rad']:.2g} rad of noise, lowest rate "
            f"{'none' if rate is None else f'{rate:.0f} Hz'}; its ideal error is "
            f"{m['ideal_max_error_rad_after_1s']:.3g} rad."
        )
    return out


__all__ = [
    "EFFECTS",
    "GAMMAS",
    "ControllerCase",
    "RobustnessResult",
    "RobustnessSettings",
    "criterion_text",
    "default_cases",
    "margins_table",
    "robustness",
]
