"""Videos of a run: its logged qpos replayed offscreen with `mujoco.Renderer` into H.264 ``.mp4``.

Headless OpenGL. MuJoCo picks its GL backend once, when ``mujoco`` is first imported
(``mujoco.rendering.classic.gl_context`` reads ``MUJOCO_GL`` at import time; checked with mujoco
4.0.1): setting ``MUJOCO_GL=egl`` after ``import mujoco`` but before the first
``mujoco.Renderer(...)`` has no effect (without a display the Renderer then fails with
"an OpenGL platform library has not been loaded"). This module therefore sets
``os.environ.setdefault("MUJOCO_GL", "egl")`` before it imports mujoco, which only helps when
it is the first to import mujoco in the process; callers that import mujoco earlier
(``delta_arc.dynamics.plants.mujoco`` does, and so does pytest collecting other test modules)
must set ``MUJOCO_GL=egl`` themselves before that import.

When no Renderer can be made in this process (wrong backend already loaded, no EGL), `render_video`
renders in a fresh Python subprocess with ``MUJOCO_GL=egl`` and then ``MUJOCO_GL=osmesa`` (Debian's
``libosmesa6``); when both fail it raises `DependencyError` naming what to install. The result
is the same file either way; the subprocess costs about a second of start-up plus saving the log.

Frames are taken at the video frame times ``t0 + k * speed / fps`` from the last tick at or before
each (real-time playback at ``speed = 1``), so a run of duration D gives ``ceil(D fps / speed)``
frames. The desired platform path is drawn into the scene as line segments, with a marker at the
current desired position and the actual path travelled so far. Each frame carries an overlay of
the simulated time, the tracking error |r| and rho_hat (drawn with Pillow, which matplotlib
already needs, in matplotlib's DejaVu Sans Mono: MuJoCo's Renderer draws no text).
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # must precede the first `import mujoco`, see above

import dataclasses  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import warnings  # noqa: E402
from dataclasses import asdict, dataclass  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from delta_arc.errors import (  # noqa: E402
    ConfigError,
    DependencyError,
    RecordingError,
    UnknownNameError,
    first_line,
)
from delta_arc.robot import mjcf  # noqa: E402
from delta_arc.sim.runlog import RunLog  # noqa: E402

FREE_CAMERA = "free"
#: The default camera: the Delta's scene camera; another robot's scene shows its first camera.
DEFAULT_CAMERA = "overview"
QUALITIES = ("fast", "scene")
FALLBACK_BACKENDS = ("egl", "osmesa")  # tried in turn, each in a fresh subprocess
FAST_SHADOW_SIZE = 1024  # [px]; the scene's 4096 costs most of a CPU-rendered frame
PLATFORM_ALPHA = 0.3  # see-through platform when the paths are drawn
MAX_PATH_SEGMENTS = 240  # per drawn path; enough for a smooth curve at video resolution
_DESIRED_RGBA = np.array([0.2, 0.85, 0.35, 1.0], dtype=np.float32)
_ACTUAL_RGBA = np.array([0.95, 0.45, 0.2, 1.0], dtype=np.float32)
_INSTALL_HINT = (
    "install EGL (Debian/Ubuntu: apt-get install libegl1 libgl1-mesa-dri) or OSMesa "
    "(apt-get install libosmesa6), or run with a display and MUJOCO_GL=glfw"
)


@dataclass(frozen=True)
class VideoSettings:
    """How a run is turned into a video.

    Attributes:
        fps: Video frame rate [Hz].
        width: Frame width [px], even (H.264 yuv420p).
        height: Frame height [px], even.
        camera: A camera of the scene (`scene_cameras`: the Delta's ``overview``, ``side``,
            ``bottom``) or ``"free"``; the default ``overview`` is the first camera of a scene
            that has none of that name (another robot's, `scene_camera`).
        speed: Playback speed-up: simulated seconds per video second (1 = real time).
        show_paths: Draw the desired path, the target and the actual path so far (the platform
            is then drawn see-through, else it hides the path under it).
        quality: ``"fast"``: a 1024 px shadow map, no multisampling and no floor reflection,
            about 3x faster on CPU Mesa and hard to tell apart at video sizes; ``"scene"``: the
            scene's own ``<visual><quality>`` (4096 px shadows, 4x multisampling), reflections.
        overlay: Write time, |r| and rho_hat into the top-left corner of each frame.
    """

    fps: float = 30.0
    width: int = 640
    height: int = 480
    camera: str = DEFAULT_CAMERA
    speed: float = 1.0
    show_paths: bool = True
    quality: str = "fast"
    overlay: bool = True

    def __post_init__(self) -> None:
        if not (isinstance(self.fps, int | float) and math.isfinite(self.fps) and self.fps > 0):
            raise ConfigError("fps", self.fps, "a finite frame rate > 0 Hz")
        if not (math.isfinite(self.speed) and self.speed > 0):
            raise ConfigError("speed", self.speed, "a finite speed-up > 0 (1 = real time)")
        if self.quality not in QUALITIES:
            raise ConfigError("quality", self.quality, f"one of {', '.join(QUALITIES)}")
        for name in ("width", "height"):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 2 or value % 2:
                raise ConfigError(
                    name, value, "an even number of pixels >= 2", "H.264 yuv420p needs even sizes"
                )


def scene_cameras(model_path: str | Path | None = None) -> list[str]:
    """Names of the cameras in a scene file (default: the committed ``scene.xml``), in order.

    Read from the XML (no MuJoCo model is compiled), so the command line can list them cheaply.
    """
    import xml.etree.ElementTree as ET

    path = Path(model_path) if model_path is not None else mjcf.models_dir() / "scene.xml"
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError):
        return []
    return [str(c.get("name")) for c in root.iter("camera") if c.get("name")]


def frame_ticks(t: np.ndarray, settings: VideoSettings, tick_dt: float | None = None) -> np.ndarray:
    """Index of the tick shown in each video frame (the last tick at or before the frame time).

    Args:
        t: (T,) tick times [s], increasing, T >= 1.
        settings: Frame rate and speed-up.
        tick_dt: Control period [s]; the median tick spacing when omitted. The run lasts
            ``t[-1] - t[0] + tick_dt``.

    Returns:
        (K,) tick indices, ``K = max(1, ceil(duration * fps / speed))``.
    """
    t = np.asarray(t, dtype=float)
    if tick_dt is None:
        tick_dt = float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    duration = float(t[-1] - t[0]) + tick_dt
    n_frames = max(1, math.ceil(duration * settings.fps / settings.speed - 1e-9))
    times = t[0] + np.arange(n_frames) * (settings.speed / settings.fps)
    ticks = np.searchsorted(t, times + 1e-9, side="right") - 1
    return np.clip(ticks, 0, len(t) - 1)


def _tick_dt(log: RunLog) -> float | None:
    rate = log.meta.get("control_rate_hz")
    if isinstance(rate, int | float) and rate > 0:
        return 1.0 / float(rate)
    return None


def _check_model(model, settings: VideoSettings, model_path: Path, nq: int) -> VideoSettings:
    """``settings`` with its camera resolved (`scene_camera`), if they fit the scene.

    Raises:
        ConfigError: For a frame larger than the offscreen buffer, or a log of another nq.
        UnknownNameError: For a camera the scene does not have.
    """
    offwidth, offheight = model.vis.global_.offwidth, model.vis.global_.offheight
    if settings.width > offwidth or settings.height > offheight:
        field = "width" if settings.width > offwidth else "height"
        raise ConfigError(
            f"{field}",
            f"{settings.width}x{settings.height}",
            f"at most the offscreen framebuffer {offwidth}x{offheight} of {model_path}",
            f'raise it with <visual><global offwidth="{max(settings.width, offwidth)}" '
            f'offheight="{max(settings.height, offheight)}"/> in the scene '
            "(generated by delta_arc.robot.mjcf.scene_xml)",
        )
    settings = dataclasses.replace(settings, camera=scene_camera(model, settings.camera))
    if nq != model.nq:
        raise ConfigError(
            "log qpos width", nq, f"nq = {model.nq} of {model_path}", "pass the run's model_path"
        )
    return settings


def scene_camera(model, camera: str) -> str:
    """The camera of ``model`` to look through for ``camera``.

    ``camera`` itself, or ``"free"``; the default `DEFAULT_CAMERA` (the Delta's ``overview``)
    in a scene that has no camera of that name (another robot's) is the scene's first camera,
    or the free camera where it has none.

    Raises:
        UnknownNameError: For another name the scene does not have.
    """
    import mujoco

    if camera == FREE_CAMERA or mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera) >= 0:
        return camera
    names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_CAMERA, c) for c in range(model.ncam)]
    if camera == DEFAULT_CAMERA:
        return names[0] if names else FREE_CAMERA
    raise UnknownNameError("camera", camera, [*names, FREE_CAMERA])


def _adjust_model(model, settings: VideoSettings) -> None:
    """Rendering tweaks on the loaded copy of the model (the files are left alone)."""
    import mujoco

    if settings.quality == "fast":
        model.vis.quality.offsamples = 0
        model.vis.quality.shadowsize = min(int(model.vis.quality.shadowsize), FAST_SHADOW_SIZE)
    if settings.show_paths:
        platform = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, mjcf.PLATFORM_BODY)
        if platform >= 0:
            model.geom_rgba[model.geom_bodyid == platform, 3] = PLATFORM_ALPHA


def check_replayable(log: RunLog) -> None:
    """Refuses a log whose replay would mean something else.

    That is a time that does not increase row by row, or a pose (qpos) that is not finite (a
    frame would show the previous pose, or garbage).

    Raises:
        ConfigError: Naming the first bad row and its time.
    """
    t = np.asarray(log["t"], dtype=float)
    if not np.all(np.isfinite(t)):
        k = int(np.argmin(np.isfinite(t)))
        raise ConfigError("log t", f"row {k}: {t[k]}", "finite times", "the log is damaged")
    steps = np.diff(t)
    if np.any(steps <= 0):
        k = int(np.argmax(steps <= 0)) + 1
        raise ConfigError(
            "log t",
            f"row {k}: {t[k]:.9g} s after {t[k - 1]:.9g} s",
            "times that increase row by row",
            "the log is damaged or two logs were joined",
        )
    finite = np.all(np.isfinite(log["qpos"]), axis=1)
    if not np.all(finite):
        k = int(np.argmin(finite))
        raise ConfigError(
            "log qpos",
            f"not finite at row {k} (t = {t[k]:.6g} s)",
            "a finite MuJoCo qpos in every row to replay",
            f"a diverged run? render its first {k} rows from Python: "
            f"render_video(log.rows(0, {k}), ...)",
        )


def render_video(
    log: RunLog,
    path: str | Path,
    settings: VideoSettings | None = None,
    *,
    model_path: str | Path | None = None,
    in_process: bool | None = None,
) -> Path:
    """Renders the run's qpos to an H.264 (yuv420p) ``.mp4`` offscreen.

    Args:
        log: The run's log (at least one tick).
        path: The video file to write (replaced atomically when done).
        settings: Frame rate, size, camera, speed-up; `VideoSettings()` when omitted.
        model_path: Scene MJCF; the committed scene of ``log.meta["variant"]`` (default
            ``"distributed"``) when omitted.
        in_process: True: render here or fail; False: always in a subprocess; None (default):
            here, else in a subprocess with EGL, then OSMesa.

    Returns:
        The written path.

    Raises:
        ConfigError: If the size exceeds the scene's offscreen framebuffer, the log is empty, or
            ``path`` is a directory or not in a writable directory (checked first).
        UnknownNameError: If the camera does not exist.
        DependencyError: If no OpenGL backend works (says what to install).
    """
    settings = settings or VideoSettings()
    path = Path(path)
    check_video_path(path)
    if len(log) == 0:
        raise ConfigError("log", "0 rows", "at least one tick to render")
    model, scene = mjcf.run_model(log.meta, model_path)
    settings = _check_model(model, settings, scene, log.arrays["qpos"].shape[1])
    if not np.all(np.isfinite(log["qpos"][0])):
        raise ConfigError(
            "log qpos", "not finite", "the MuJoCo qpos of every tick", "run with record_qpos=True"
        )
    _adjust_model(model, settings)
    failures: list[str] = []
    if in_process is not False:
        problem = _in_process_problem()
        renderer = None
        if problem is None:
            try:
                renderer = _make_renderer(model, settings)
            except Exception as exc:  # any GL failure: no context, missing library, ...
                problem = first_line(exc)
                _FAILED_HERE.append(problem)  # MuJoCo aborts the process on a second try
        if renderer is not None:
            with renderer:
                return _render(renderer, model, log, path, settings)
        where = f"in this process (mujoco loaded GL backend {_loaded_backend()!r})"
        if in_process:
            raise DependencyError(
                f"cannot create a MuJoCo Renderer {where}: {problem}; MUJOCO_GL counts only "
                f"before mujoco is first imported; {_INSTALL_HINT}"
            )
        failures.append(f"{where}: {problem}")
    return _render_in_subprocess(log, path, settings, scene, failures)


def save_frame(
    log: RunLog,
    path: str | Path,
    settings: VideoSettings | None = None,
    *,
    tick: int = -1,
    model_path: str | Path | None = None,
) -> Path:
    """Renders one tick of the run (default: the last) offscreen to a PNG, paths drawn.

    Args:
        log: The run's log, with its qpos.
        path: The PNG to write (replaced atomically).
        settings: Size, camera and quality (the video's; its frame rate is unused).
        tick: The row of the log to show; a row without a finite qpos (a divergence) shows
            the last finite one before it.
        model_path: Scene MJCF; the run's committed scene when omitted.

    Raises:
        ConfigError: For an empty log or one without qpos.
        DependencyError: If no OpenGL backend works in this process.
    """
    import mujoco
    from PIL import Image

    settings = settings or VideoSettings()
    path = Path(path)
    if len(log) == 0:
        raise ConfigError("log", "0 rows", "at least one tick to render")
    qpos = log["qpos"]
    finite = np.flatnonzero(np.all(np.isfinite(qpos), axis=1))
    row = tick % len(log)
    if not finite.size or finite[0] > row:
        raise ConfigError("log qpos", "not finite", "the MuJoCo qpos of the tick shown")
    row = int(finite[finite <= row][-1])
    model, scene = mjcf.run_model(log.meta, model_path)
    settings = _check_model(model, settings, scene, qpos.shape[1])
    _adjust_model(model, settings)
    try:
        renderer = _make_renderer(model, settings)
    except Exception as exc:
        raise DependencyError(
            f"cannot create a MuJoCo Renderer for the screenshot: {first_line(exc)}; "
            f"{_INSTALL_HINT}"
        ) from None
    data = mujoco.MjData(model)
    data.qpos[:] = qpos[row]
    mujoco.mj_kinematics(model, data)
    mujoco.mj_camlight(model, data)
    camera = -1 if settings.camera == FREE_CAMERA else settings.camera
    with renderer:
        renderer.update_scene(data, camera=camera)
        if settings.show_paths:
            line_px = max(1.0, settings.height / 240)
            grid = np.unique(np.linspace(0, len(log) - 1, MAX_PATH_SEGMENTS + 1).round())
            grid = grid.astype(int)
            trail = np.append(grid[grid < row], row)
            _add_polyline(renderer.scene, log["platform_pos_d"][grid], _DESIRED_RGBA, line_px)
            _add_polyline(renderer.scene, log["platform_pos"][trail], _ACTUAL_RGBA, line_px)
        frame = renderer.render()
    tmp = path.with_name(f".{path.stem}.tmp-{os.getpid()}.png")
    Image.fromarray(frame).save(tmp)
    tmp.replace(path)
    return path


def check_video_path(path: str | Path) -> None:
    """Refuses a video path that cannot be written, before any frame is rendered.

    Raises:
        ConfigError: If ``path`` is a directory, or its directory is missing or not writable.
    """
    path = Path(path)
    if path.is_dir():
        raise ConfigError(
            "video path", str(path), "a file, not a directory", f"e.g. {path / 'video.mp4'}"
        )
    parent = path.parent
    if parent.exists():
        try:  # a real write: access() says yes to root on read-only places such as /proc
            fd, probe = tempfile.mkstemp(prefix=".probe-", dir=parent)
        except OSError as exc:
            raise ConfigError(
                "video path", str(path), "a file in a writable directory", exc.strerror or ""
            ) from None
        os.close(fd)
        os.unlink(probe)


#: The first in-process Renderer failure, if any: after a failed GL context MuJoCo aborts the
#: process (SIGABRT) on the next attempt, so later calls go straight to the subprocess.
_FAILED_HERE: list[str] = []


def _in_process_problem() -> str | None:
    """Why a Renderer cannot be made in this process, when that is known without trying."""
    if _FAILED_HERE:
        return f"an earlier Renderer failed here ({_FAILED_HERE[0]})"
    backend = _loaded_backend()
    if backend == "unavailable":
        return "mujoco found no usable GL backend when it was imported"
    no_display = not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    if backend in ("glfw", "glx") and sys.platform.startswith("linux") and no_display:
        return f"{backend} needs a display and there is none"
    return None


def _loaded_backend() -> str:
    """The GL backend mujoco loaded when imported (``egl``, ``glfw``, ...), not MUJOCO_GL now."""
    import mujoco

    context = getattr(mujoco, "GLContext", None)
    module = getattr(context, "__module__", "") or ""
    if context is None or context.__name__.startswith("_Missing"):
        return "unavailable"
    return module.split(".")[1] if module.startswith("mujoco.") else module


def _make_renderer(model, settings: VideoSettings):
    import mujoco

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # GLFW's "DISPLAY is missing" warnings before it fails
        return mujoco.Renderer(model, settings.height, settings.width)


def _render(renderer, model, log: RunLog, path: Path, settings: VideoSettings) -> Path:
    import imageio_ffmpeg
    import mujoco

    data = mujoco.MjData(model)
    ticks = frame_ticks(log["t"], settings, _tick_dt(log))
    qpos = log["qpos"]
    # A row without a finite qpos (a NaN at divergence) shows the last finite one before it.
    index = np.where(np.all(np.isfinite(qpos), axis=1), np.arange(len(qpos)), 0)
    ticks = np.maximum.accumulate(index)[ticks]
    desired = log["platform_pos_d"]
    actual = log["platform_pos"]
    grid = np.unique(np.linspace(0, len(log) - 1, MAX_PATH_SEGMENTS + 1).round().astype(int))
    camera = -1 if settings.camera == FREE_CAMERA else settings.camera
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.tmp-{os.getpid()}" + (path.suffix or ".mp4"))
    writer = imageio_ffmpeg.write_frames(
        str(tmp),
        (settings.width, settings.height),
        fps=settings.fps,
        codec="libx264",
        pix_fmt_out="yuv420p",
        macro_block_size=2,
        ffmpeg_log_level="error",
        output_params=["-preset", "veryfast"],  # leaves the CPU to the (Mesa) renderer
    )
    writer.send(None)
    line_px = max(1.0, settings.height / 240)
    overlay = _Overlay(settings.height) if settings.overlay else None
    r_norm = np.linalg.norm(log.r, axis=1)
    rho_hat = log["rho_hat"] if "rho_hat" in log.controller_signals() else None
    t = log["t"]
    try:
        for tick in ticks:
            data.qpos[:] = qpos[tick]
            mujoco.mj_kinematics(model, data)
            mujoco.mj_camlight(model, data)
            renderer.update_scene(data, camera=camera)
            if settings.quality == "fast":
                renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = False
            if settings.show_paths:
                scene = renderer.scene
                _add_polyline(scene, desired[grid], _DESIRED_RGBA, line_px)
                trail = np.append(grid[grid < tick], tick)
                _add_polyline(scene, actual[trail], _ACTUAL_RGBA, line_px)
                _add_sphere(scene, desired[tick], 0.008, _DESIRED_RGBA)
            frame = renderer.render()
            if overlay is not None:
                text = [f"t       {t[tick]:7.3f} s", f"|r|     {r_norm[tick]:7.4f} rad"]
                if rho_hat is not None:  # a controller that does not adapt shows no nan row
                    text.append(f"rho_hat {rho_hat[tick]:7.4f}")
                frame = overlay.draw(frame, text)
            writer.send(np.ascontiguousarray(frame))
    except BaseException:
        writer.close()
        tmp.unlink(missing_ok=True)
        raise
    writer.close()
    tmp.replace(path)
    return path


class _Overlay:
    """Lines of text on a darkened box in a frame's top-left corner (Pillow, DejaVu Sans Mono)."""

    def __init__(self, height_px: int) -> None:
        from PIL import ImageFont

        size = max(10, round(height_px / 30))
        try:
            import matplotlib

            font_file = Path(matplotlib.get_data_path()) / "fonts" / "ttf" / "DejaVuSansMono.ttf"
            self.font = ImageFont.truetype(str(font_file), size)
        except (ImportError, OSError):  # no FreeType or no font file: Pillow's bitmap font
            self.font = ImageFont.load_default()  # type: ignore[assignment]
        self.size = size
        from PIL import Image, ImageDraw

        self._measure = ImageDraw.Draw(Image.new("RGB", (1, 1)))

    def draw(self, frame: np.ndarray, lines) -> np.ndarray:
        """``frame`` (H, W, 3) uint8 with ``lines`` written on it (a new array)."""
        from PIL import Image, ImageDraw

        pad = max(2, self.size // 3)
        text = "\n".join(lines)
        _, _, right, bottom = self._measure.multiline_textbbox((pad, pad), text, font=self.font)
        height, width = min(frame.shape[0], bottom + pad), min(frame.shape[1], right + pad)
        out = np.array(frame)
        corner = Image.fromarray(out[:height, :width] // 3)  # darken behind the text
        ImageDraw.Draw(corner).multiline_text((pad, pad), text, font=self.font, fill="white")
        out[:height, :width] = np.asarray(corner)
        return out


def _add_polyline(scene, points: np.ndarray, rgba: np.ndarray, width_px: float) -> None:
    import mujoco

    points = points[np.all(np.isfinite(points), axis=1)]
    for a, b in zip(points[:-1], points[1:], strict=True):
        if scene.ngeom >= scene.maxgeom:
            return
        geom = scene.geoms[scene.ngeom]
        mujoco.mjv_initGeom(
            geom, mujoco.mjtGeom.mjGEOM_LINE, np.zeros(3), a, np.eye(3).ravel(), rgba
        )
        mujoco.mjv_connector(geom, mujoco.mjtGeom.mjGEOM_LINE, width_px, a, b)
        scene.ngeom += 1


def _add_sphere(scene, center: np.ndarray, radius: float, rgba: np.ndarray) -> None:
    import mujoco

    if scene.ngeom >= scene.maxgeom or not np.all(np.isfinite(center)):
        return
    mujoco.mjv_initGeom(
        scene.geoms[scene.ngeom],
        mujoco.mjtGeom.mjGEOM_SPHERE,
        np.full(3, radius),
        center,
        np.eye(3).ravel(),
        rgba,
    )
    scene.ngeom += 1


# --- the subprocess fallback ---------------------------------------------------------------------


def _render_in_subprocess(
    log: RunLog, path: Path, settings: VideoSettings, model_path: Path, failures: list[str]
) -> Path:
    with tempfile.TemporaryDirectory(prefix="delta_arc_render_") as tmp:
        log_path = log.save(Path(tmp) / "log.npz")
        for backend in FALLBACK_BACKENDS:
            env = dict(os.environ, MUJOCO_GL=backend, PYOPENGL_PLATFORM=backend)
            command = [
                sys.executable,
                "-m",
                "delta_arc.outputs.render",
                str(log_path),
                str(path),
                json.dumps(asdict(settings)),
                str(model_path),
            ]
            done = subprocess.run(command, env=env, capture_output=True, text=True, check=False)
            if done.returncode == 0:
                return path
            lines = (done.stderr or done.stdout or "").strip().splitlines()
            failures.append(f"subprocess MUJOCO_GL={backend}: {lines[-1] if lines else 'failed'}")
    raise DependencyError(
        "no OpenGL backend could render offscreen (" + "; ".join(failures) + f"); {_INSTALL_HINT}"
    )


def _worker(argv: list[str]) -> int:
    """``python -m delta_arc.outputs.render LOG.npz OUT.mp4 SETTINGS MODEL``: render or fail."""
    if len(argv) != 4:
        print(
            "usage: python -m delta_arc.outputs.render LOG.npz OUT.mp4 SETTINGS_JSON MODEL",
            file=sys.stderr,
        )
        return 2
    log_path, out, settings_json, model_path = argv
    try:
        log = RunLog.load(log_path)
        settings = VideoSettings(**json.loads(settings_json))
        render_video(log, out, settings, model_path=model_path, in_process=True)
    except Exception as exc:  # reported to the parent, which tries the next backend
        print(f"{type(exc).__name__}: {first_line(exc)}", file=sys.stderr)
        return 1
    return 0


# --- reading a video back ------------------------------------------------------------------------


@dataclass(frozen=True)
class VideoInfo:
    """Frame count and size of a video file (read with imageio-ffmpeg's ffmpeg).

    Attributes:
        frames: Number of frames.
        duration_s: Duration [s].
        width: [px].
        height: [px].
        fps: Frame rate [Hz].
        codec: Video codec name (``h264``).
        pix_fmt: Pixel format (``yuv420p``).
    """

    frames: int
    duration_s: float
    width: int
    height: int
    fps: float
    codec: str
    pix_fmt: str


def probe_video(path: str | Path) -> VideoInfo:
    """Frame count, duration, size, rate, codec and pixel format of a video.

    Raises:
        RecordingError: If the file is missing or ffmpeg cannot read it.
    """
    import imageio_ffmpeg

    path = Path(path)
    if not path.is_file():
        raise RecordingError(path, "no such video file")
    try:
        reader = imageio_ffmpeg.read_frames(str(path))
        meta = reader.__next__()
        reader.close()
        frames, seconds = imageio_ffmpeg.count_frames_and_secs(str(path))
    except (RuntimeError, OSError, StopIteration) as exc:
        raise RecordingError(path, f"ffmpeg cannot read it ({first_line(exc)})") from None
    codec = str(meta.get("codec", ""))
    return VideoInfo(
        frames=int(frames),
        duration_s=float(seconds),
        width=int(meta["size"][0]),
        height=int(meta["size"][1]),
        fps=float(meta["fps"]),
        codec=codec.split()[0] if codec else "",
        pix_fmt=str(meta.get("pix_fmt", "")).split("(")[0].strip(),
    )


if __name__ == "__main__":
    raise SystemExit(_worker(sys.argv[1:]))
