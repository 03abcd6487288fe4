"""One run into a directory: summary.json, log.npz, paper-style figures, run.rrd and video.mp4.

What ``delta-arc simulate`` does, as a library function the sweeps and the reproduction reuse.
Everything that was logged is written even when the run diverged or was interrupted.
"""

from __future__ import annotations

import json
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from delta_arc.control import Controller
from delta_arc.sim import runner
from delta_arc.sim.scenario import Scenario
from delta_arc.trajectory import Trajectory


@dataclass(frozen=True)
class Outputs:
    """Which artefacts to write besides summary.json and log.npz.

    Attributes:
        figures: Paper-style PNGs.
        rrd: The Rerun recording ``run.rrd``.
        spawn: Also stream the recording to a spawned viewer.
        connect: Also stream the recording to a viewer at this address.
        video: ``video.mp4``.
        video_settings: Keyword arguments of `delta_arc.outputs.render.VideoSettings`.
    """

    figures: bool = True
    rrd: bool = True
    spawn: bool = False
    connect: str | None = None
    video: bool = False
    video_settings: dict[str, Any] = field(default_factory=dict)


def jsonable(x: Any) -> Any:
    """Floats that are nan/inf become None so the JSON is standard."""
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, dict):
        return {k: jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [jsonable(v) for v in x]
    return x


def simulate_to_directory(
    scenario: Scenario,
    out_dir: str | Path,
    outputs: Outputs | None = None,
    progress: bool = False,
    *,
    controller: Controller | None = None,
    trajectory: Trajectory | None = None,
    overwrite: bool = False,
) -> tuple[runner.RunResult, dict[str, Path]]:
    """Runs a scenario and writes its artefacts into ``out_dir``.

    Args:
        scenario: What to run.
        out_dir: The run directory.
        outputs: Which artefacts besides summary.json and log.npz.
        progress: Show progress on stderr.
        controller: A controller object instead of the scenario's (see `runner.run`).
        trajectory: A trajectory instead of the scenario's.
        overwrite: Replace an existing run directory.

    Returns:
        The run result and ``{artefact: path}`` of what was written.
    """
    outputs = outputs or Outputs()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    needs_qpos = outputs.rrd or outputs.video or outputs.spawn or outputs.connect is not None
    result = runner.run(
        scenario,
        controller=controller,
        trajectory=trajectory,
        progress=_bar() if progress else None,
        record_qpos=needs_qpos,
    )
    written: dict[str, Path] = {}
    summary_path = out / "summary.json"
    summary_path.write_text(json.dumps(jsonable(result.summary), indent=2) + "\n")
    written["summary"] = summary_path
    written["log"] = result.log.save(out / "log.npz")
    if result.log.size == 0:
        return result, written
    if outputs.figures:
        from delta_arc.outputs.plots import write_run_figures

        for path in write_run_figures(result.log, out):
            written[path.stem] = path
    if outputs.rrd or outputs.spawn or outputs.connect:
        from delta_arc.outputs.recording import write_recording

        rrd = write_recording(
            result.log,
            out / "run.rrd" if outputs.rrd else None,
            spawn=outputs.spawn,
            connect=outputs.connect,
        )
        if rrd is not None:
            written["rrd"] = rrd
    if outputs.video:
        from delta_arc.outputs.render import VideoSettings, render_video

        written["video"] = render_video(
            result.log, out / "video.mp4", VideoSettings(**outputs.video_settings)
        )
    return result, written


def _bar():
    """A tqdm progress callback for `runner.run`."""
    from tqdm import tqdm

    bars: dict[str, Any] = {}

    def progress(phase: str, done: int, total: int) -> None:
        if phase == "compile":
            if not done:
                print("compiling the control loop (first run on this machine)...", file=sys.stderr)
            return
        bar = bars.get(phase)
        if bar is None:
            bar = bars[phase] = tqdm(total=total, unit="tick", desc=phase, leave=False)
        bar.update(done - bar.n)
        if done >= total:
            bar.close()

    return progress
