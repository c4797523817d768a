"""Offscreen MP4 replay of a logged trial.

Why rendering happens in a child process: MuJoCo picks its OpenGL library from ``MUJOCO_GL``
once, when ``mujoco`` is first imported, and ``import mujoco`` itself fails when that variable
names a library that is not installed. The caller (the CLI, a test, a notebook) has usually
imported ``mujoco`` long before a video is wanted, with whatever ``MUJOCO_GL`` it had. So
:func:`render_video` never renders in the caller's process. It

1. picks a backend with :func:`ensure_gl` (``MUJOCO_GL`` if the caller set it, else the first
   of ``egl`` and ``osmesa`` that a throw-away subprocess can open a renderer with),
2. writes the model (MJB) and the per-frame ``qpos`` into a temporary folder,
3. starts ``python -c ...`` with ``MUJOCO_GL`` (and ``PYOPENGL_PLATFORM``) set *before* that
   interpreter imports ``mujoco``; the child renders each frame and streams raw RGB bytes on
   its stdout,
4. draws the text overlay in the parent (so an overlay callable needs no pickling) and pipes
   the frames to imageio-ffmpeg's bundled ``ffmpeg`` (H.264, yuv420p), writing the MP4
   atomically.

When no backend works, :class:`RenderUnavailable` says which system packages to install;
:func:`require_gl` makes the same check up front, as a `MartaInputError`, so that a command
can refuse before it simulates anything. Only this module reads ``MUJOCO_GL``.
"""

from __future__ import annotations

import functools
import json
import math
import os
import subprocess
import sys
import tempfile
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from marta.errors import MartaInputError

if TYPE_CHECKING:  # mujoco is imported lazily: this module must not pick a GL backend.
    import mujoco

__all__ = [
    "GL_BACKENDS",
    "RenderUnavailable",
    "default_scene_path",
    "ensure_gl",
    "frame_indices",
    "render_trial_video",
    "render_video",
    "require_gl",
]

#: Headless backends tried, in order, when ``MUJOCO_GL`` is unset.
GL_BACKENDS: tuple[str, ...] = ("egl", "osmesa")

#: The one install line for offscreen rendering (Debian/Ubuntu).
INSTALL_LINE = "apt-get install libegl1 libopengl0 libgl1-mesa-dri (or libosmesa6)"
#: Shared library -> Debian package that provides it, for naming what is missing.
_GL_LIBRARIES: tuple[tuple[str, str], ...] = (
    ("EGL", "libegl1"),
    ("OpenGL", "libopengl0"),
    ("OSMesa", "libosmesa6"),
)
_INSTALL_HINT = (
    "no OpenGL for offscreen rendering: install libegl1 libopengl0 libgl1-mesa-dri (egl) "
    "or libosmesa6 (osmesa), or set MUJOCO_GL to a working backend"
)
_PROBE = (
    "import mujoco\n"
    "r = mujoco.Renderer(mujoco.MjModel.from_xml_string('<mujoco/>'), 8, 8)\n"
    "r.render()\n"
    "r.close()\n"
)
# Exit status the worker uses for "could not open a GL context", so the parent can tell a
# missing GL library (RenderUnavailable) from any other failure (RuntimeError).
_GL_FAILED = 3
# x264 constant-rate factor: 28 keeps a 35 s, 640x480 walk at roughly 1-2 MB while the robot
# stays sharp; "veryfast" because encoding should not be slower than llvmpipe rendering.
_CRF = 28
_PRESET = "veryfast"


class RenderUnavailable(RuntimeError):  # noqa: N818 - the name is the public contract
    """No OpenGL backend can open an offscreen context in this environment."""


def _child_env(backend: str) -> dict[str, str]:
    """Environment for a child interpreter that must import mujoco with ``backend``."""
    env = dict(os.environ)
    env["MUJOCO_GL"] = backend
    # mujoco refuses to import when PYOPENGL_PLATFORM disagrees with MUJOCO_GL, so make them
    # agree instead of inheriting whatever the parent had.
    if backend in ("egl", "osmesa"):
        env["PYOPENGL_PLATFORM"] = backend
    else:
        env.pop("PYOPENGL_PLATFORM", None)
    # The child must import this very package, even when it is run from a source tree that is
    # not installed.
    src = str(Path(__file__).resolve().parents[2])
    env["PYTHONPATH"] = os.pathsep.join(p for p in (src, env.get("PYTHONPATH", "")) if p)
    return env


@functools.cache
def _backend_works(backend: str) -> bool:
    """Whether a fresh interpreter with ``MUJOCO_GL=backend`` can render (cached per process)."""
    try:
        proc = subprocess.run(
            [sys.executable, "-c", _PROBE],
            env=_child_env(backend),
            capture_output=True,
            timeout=120,
            check=False,
        )
    except (OSError, subprocess.TimeoutExpired):
        return False
    return proc.returncode == 0


def ensure_gl() -> str:
    """Return the ``MUJOCO_GL`` value offscreen rendering should use.

    ``MUJOCO_GL`` from the environment wins when set (it is not probed: the caller chose it,
    and a failure surfaces from :func:`render_video`). Otherwise ``egl`` and then ``osmesa``
    are probed, each in a subprocess, because a failed ``import mujoco`` cannot be undone in
    this one. The environment of this process is left unchanged.

    Returns:
        The backend name, e.g. ``"egl"``.

    Raises:
        RenderUnavailable: ``MUJOCO_GL`` is unset and neither backend works.
    """
    chosen = os.environ.get("MUJOCO_GL", "").strip()
    if chosen:
        return chosen
    for backend in GL_BACKENDS:
        if _backend_works(backend):
            return backend
    raise RenderUnavailable(_INSTALL_HINT)


def _missing_gl_packages() -> list[str]:
    """Debian packages whose GL library the dynamic loader cannot find."""
    import ctypes.util

    return [pkg for lib, pkg in _GL_LIBRARIES if ctypes.util.find_library(lib) is None]


def require_gl() -> None:
    """Check that an offscreen OpenGL context can be created, before any work is done.

    Probes ``MUJOCO_GL`` when it is set, else ``egl`` and then ``osmesa``, each in a throw-away
    subprocess (about a second, cached per process), exactly as :func:`render_video` will
    use them. Commands that will write a video call this first, so a missing library costs
    a one-line error instead of a finished simulation without its video.

    Raises:
        MartaInputError: No backend works; the one-line message names the missing packages
            and the install line (the CLI exits with status 2).
    """
    chosen = os.environ.get("MUJOCO_GL", "").strip()
    if chosen:
        if _backend_works(chosen):
            return
        raise MartaInputError(
            f"video: MUJOCO_GL={chosen} cannot open an offscreen OpenGL context; unset it "
            f"(egl or osmesa are then tried) or install the libraries: {INSTALL_LINE}"
        )
    if any(_backend_works(backend) for backend in GL_BACKENDS):
        return
    missing = _missing_gl_packages()
    what = f"missing {', '.join(missing)}" if missing else "neither EGL nor OSMesa works"
    raise MartaInputError(
        f"video: no offscreen OpenGL ({what}): {INSTALL_LINE}, or leave the video out"
    )


def frame_indices(times: np.ndarray, fps: float) -> np.ndarray:
    """Map video frames to log samples by time.

    Frame ``k`` is shown at ``times[0] + k / fps`` and shows the latest sample whose time is
    not later than that. Frames run while that time is within the log, so a 35 s log at
    100 Hz gives 1050 frames at 30 fps.

    Args:
        times: Sample times [s], non-decreasing, shape (n,).
        fps: Frame rate [1/s].

    Returns:
        Sample index per frame, shape (n_frames,), dtype int.

    Raises:
        MartaInputError: Empty or decreasing ``times`` or a non-positive ``fps``.
    """
    times = np.asarray(times, dtype=float)
    if times.ndim != 1 or times.size == 0:
        raise MartaInputError("video: 'times' must be a non-empty 1-D array")
    if np.any(np.diff(times) < 0) or not np.all(np.isfinite(times)):
        raise MartaInputError("video: 'times' must be finite and non-decreasing")
    if not fps > 0:
        raise MartaInputError(f"video: fps must be > 0, got {fps}")
    span = float(times[-1] - times[0])
    # The small tolerance keeps a sample that lies exactly on a frame time (35.0 * 30) from
    # being lost to float rounding.
    n_frames = int(math.floor(span * fps + 1e-6)) + 1
    frame_t = times[0] + np.arange(n_frames) / fps
    idx = np.searchsorted(times, frame_t + 1e-9, side="right") - 1
    return np.clip(idx, 0, times.size - 1)


def _default_overlay_text(t: float, dx: float | None, label: str | None) -> list[str]:
    """Lines of the default overlay."""
    lines = [f"t = {t:.2f} s"]
    if dx is not None and math.isfinite(dx):
        lines.append(f"dx = {dx:+.2f} m")
    if label:
        lines.insert(0, label)
    return lines


class _TextOverlay:
    """Draws a few lines of text in a dark box in the top-left corner (PIL, else nothing)."""

    def __init__(self, height: int) -> None:
        try:
            from PIL import Image, ImageDraw, ImageFont
        except ImportError:  # pragma: no cover - Pillow comes with matplotlib
            self._ok = False
            return
        self._ok = True
        self._image_mod = Image
        self._draw_mod = ImageDraw
        size = max(12, height // 24)
        try:
            self._font = ImageFont.load_default(size=size)
        except TypeError:  # pragma: no cover - Pillow < 10.1 has only the bitmap font
            self._font = ImageFont.load_default()
        self._pad = max(4, size // 3)

    def __call__(self, frame: np.ndarray, lines: list[str]) -> np.ndarray:
        if not self._ok or not lines:
            return frame
        image = self._image_mod.fromarray(frame)
        draw = self._draw_mod.Draw(image, "RGBA")
        text = "\n".join(lines)
        left, top, right, bottom = draw.multiline_textbbox((0, 0), text, font=self._font)
        pad = self._pad
        draw.rectangle(
            (pad, pad, pad + right - left + 2 * pad, pad + bottom - top + 2 * pad),
            fill=(0, 0, 0, 150),
        )
        draw.multiline_text(
            (2 * pad - left, 2 * pad - top), text, font=self._font, fill=(255, 255, 255, 255)
        )
        return np.array(image)  # writable, so a user overlay may draw in place


def render_video(
    model: mujoco.MjModel | str | os.PathLike[str],
    qpos: np.ndarray,
    times: np.ndarray,
    out_path: str | os.PathLike[str],
    *,
    fps: int = 30,
    width: int = 640,
    height: int = 480,
    track_body: str = "pelvis",
    distance: float = 2.0,
    azimuth: float = -135.0,
    elevation: float = -15.0,
    dx: np.ndarray | None = None,
    label: str | None = None,
    overlay: Callable[[np.ndarray, float, int], np.ndarray | None] | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> Path:
    """Render a logged trajectory to an H.264 MP4, following the robot.

    Rendering runs in a child interpreter whose ``MUJOCO_GL`` is set before it imports
    ``mujoco`` (see the module docstring), so it works whatever this process imported.

    The camera is a free camera whose look-at point follows ``track_body`` in x and y at a
    fixed height (the body's height in the first frame, times 0.8), seen from the front-left
    (``azimuth`` -135°: MuJoCo's azimuth is the viewing direction, 0° looking along +x,
    the walking direction). Shadows and reflections are off, because they dominate the cost
    of software (llvmpipe/osmesa) rendering.

    Args:
        model: The model the ``qpos`` belongs to, or a path to its MJCF/MJB file.
        qpos: Generalized positions per log sample, shape (n, model.nq).
        times: Sample times [s], shape (n,), non-decreasing (see :func:`frame_indices`).
        out_path: The ``.mp4`` file to write (replaced atomically).
        fps: Video frame rate [1/s].
        width: Frame width [px], even.
        height: Frame height [px], even.
        track_body: Body the camera follows; falls back to body 1 when absent.
        distance: Camera distance from the look-at point [m].
        azimuth: Camera azimuth [deg].
        elevation: Camera elevation [deg] (negative looks down).
        dx: Optional forward distance per sample [m], shown in the overlay.
        label: Optional first overlay line (e.g. the experiment name).
        overlay: Optional ``f(frame, t, sample_index)`` called after the default text; it may
            draw into the (H, W, 3) uint8 frame in place or return a new one.
        progress: Optional ``f(frames_done, frames_total)`` callback.

    Returns:
        ``out_path`` as a :class:`~pathlib.Path`.

    Raises:
        MartaInputError: Shapes or values of the inputs are wrong.
        RenderUnavailable: No OpenGL backend can render offscreen.
        RuntimeError: The render worker or ffmpeg failed for another reason.
    """
    out_path = Path(out_path)
    if isinstance(model, str | os.PathLike):
        model = _load_model(Path(model))
    qpos = np.asarray(qpos, dtype=np.float64)
    times = np.asarray(times, dtype=float)
    if qpos.ndim != 2 or qpos.shape[1] != model.nq:
        raise MartaInputError(f"video: qpos must have shape (n, {model.nq}), got {qpos.shape}")
    if times.shape != (qpos.shape[0],):
        raise MartaInputError(f"video: times must have shape ({qpos.shape[0]},), got {times.shape}")
    if not np.all(np.isfinite(qpos)):
        raise MartaInputError("video: qpos contains NaN or Inf")
    if width < 16 or height < 16 or width % 2 or height % 2:
        # yuv420p subsamples colour 2x2, so H.264 needs even sides.
        raise MartaInputError(f"video: frame size {width}x{height} must be even and >= 16")
    if dx is not None:
        dx = np.asarray(dx, dtype=float)
        if dx.shape != times.shape:
            raise MartaInputError(f"video: dx must have shape {times.shape}, got {dx.shape}")
    idx = frame_indices(times, fps)
    backend = ensure_gl()

    text = _TextOverlay(height)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    # A random name created exclusively beside the target: no other writer can collide with
    # it, and the rename below is atomic. Any failure deletes it, so the final name only
    # ever holds a complete video.
    fd, partial_name = tempfile.mkstemp(
        prefix=f".{out_path.stem}.", suffix=".partial.mp4", dir=out_path.parent
    )
    os.close(fd)
    partial = Path(partial_name)
    try:
        done, returncode, err = _encode(
            partial,
            model,
            qpos[idx],
            times=times,
            idx=idx,
            backend=backend,
            text=text,
            fps=fps,
            size=(width, height),
            spec={
                "width": width,
                "height": height,
                "track_body": track_body,
                "distance": distance,
                "azimuth": azimuth,
                "elevation": elevation,
            },
            dx=dx,
            label=label,
            overlay=overlay,
            progress=progress,
        )
        if done < idx.size:
            tail = err[-1500:] if err else "(no output)"
            if returncode == _GL_FAILED:
                raise RenderUnavailable(f"{_INSTALL_HINT} (MUJOCO_GL={backend}: {tail})")
            raise RuntimeError(
                f"video: render worker stopped after {done}/{idx.size} frames "
                f"(exit {returncode}): {tail}"
            )
        # mkstemp creates the file private (0600); a video is for sharing.
        os.chmod(partial, 0o644)
        os.replace(partial, out_path)
    except BaseException:
        partial.unlink(missing_ok=True)
        raise
    return out_path


def _encode(
    partial: Path,
    model: mujoco.MjModel,
    frames: np.ndarray,
    *,
    times: np.ndarray,
    idx: np.ndarray,
    backend: str,
    text: _TextOverlay,
    fps: int,
    size: tuple[int, int],
    spec: dict[str, object],
    dx: np.ndarray | None,
    label: str | None,
    overlay: Callable[[np.ndarray, float, int], np.ndarray | None] | None,
    progress: Callable[[int, int], None] | None,
) -> tuple[int, int | None, str]:
    """Render `frames` (qpos rows) in the worker and encode them into `partial`.

    Returns:
        ``(frames written, worker exit status, worker stderr)``.

    Raises:
        OSError, RuntimeError: ffmpeg failed (e.g. the disk is full).
    """
    import imageio_ffmpeg
    import mujoco

    width, height = size
    frame_bytes = width * height * 3
    with tempfile.TemporaryDirectory(prefix="marta-video-") as tmp:
        job = Path(tmp)
        mujoco.mj_saveModel(model, str(job / "model.mjb"))
        np.save(job / "qpos.npy", frames, allow_pickle=False)
        (job / "job.json").write_text(json.dumps(spec))
        stderr_path = job / "stderr.txt"
        done = 0
        with stderr_path.open("wb") as stderr:
            proc = subprocess.Popen(
                [sys.executable, "-c", _WORKER_CMD, str(job)],
                env=_child_env(backend),
                stdout=subprocess.PIPE,
                stderr=stderr,
            )
            try:
                writer = imageio_ffmpeg.write_frames(
                    str(partial),
                    (width, height),
                    fps=fps,
                    codec="libx264",
                    pix_fmt_out="yuv420p",
                    quality=None,
                    macro_block_size=2,
                    output_params=[
                        "-crf",
                        str(_CRF),
                        "-preset",
                        _PRESET,
                        "-movflags",
                        "+faststart",
                    ],
                )
                writer.send(None)  # start the generator (and ffmpeg)
                try:
                    assert proc.stdout is not None
                    for k, i in enumerate(idx):
                        raw = proc.stdout.read(frame_bytes)
                        if len(raw) != frame_bytes:
                            break
                        frame = np.frombuffer(raw, np.uint8).reshape(height, width, 3).copy()
                        t_k = float(times[0] + k / fps)
                        frame = text(
                            frame,
                            _default_overlay_text(t_k, None if dx is None else float(dx[i]), label),
                        )
                        if overlay is not None:
                            result = overlay(frame, t_k, int(i))
                            if result is not None:
                                frame = np.ascontiguousarray(result, dtype=np.uint8)
                        writer.send(frame)
                        done += 1
                        if progress is not None:
                            progress(done, idx.size)
                finally:
                    writer.close()  # raises when ffmpeg failed (e.g. no space left)
            finally:
                if proc.poll() is None and done < idx.size:
                    proc.kill()
                proc.wait()
        err = stderr_path.read_text(errors="replace").strip()
    return done, proc.returncode, err


def _load_model(path: Path) -> mujoco.MjModel:
    """Load an MJCF (``.xml``) or MJB file, with a clear error when it is missing."""
    import mujoco

    if not path.is_file():
        raise MartaInputError(f"video: no such model file {path}")
    if path.suffix.lower() == ".mjb":
        return mujoco.MjModel.from_binary_path(str(path))
    try:
        return mujoco.MjModel.from_xml_path(str(path))
    except ValueError as exc:
        raise MartaInputError(f"video: cannot load model {path}: {exc}") from exc


def default_scene_path() -> Path:
    """Return the path of the packaged Marta scene (``models/marta/scene.xml``)."""
    return Path(__file__).resolve().parents[1] / "models" / "marta" / "scene.xml"


def render_trial_video(
    log: Mapping[str, np.ndarray],
    out_path: str | os.PathLike[str],
    *,
    model: mujoco.MjModel | str | os.PathLike[str] | None = None,
    label: str | None = None,
    **kwargs,
) -> Path:
    """Render a trial log (see :func:`marta.reporting.plots.load_trial_log`) to an MP4.

    The overlay shows the time and the forward distance of the mid-ankle reference from its
    start, ``ref_xy[:, 0] - ref_xy[0, 0]`` [m].

    Args:
        log: Trial log with ``t``, ``qpos`` and ``ref_xy``.
        out_path: The ``.mp4`` file to write.
        model: The model the log was recorded with; default :func:`default_scene_path`.
        label: Optional first overlay line.
        **kwargs: Passed on to :func:`render_video` (fps, width, height, ...).

    Returns:
        ``out_path`` as a :class:`~pathlib.Path`.
    """
    if model is None:
        model = default_scene_path()
    dx = None
    if "ref_xy" in log:
        ref = np.asarray(log["ref_xy"], dtype=float)
        dx = ref[:, 0] - ref[0, 0]
    return render_video(model, log["qpos"], log["t"], out_path, dx=dx, label=label, **kwargs)


# --------------------------------------------------------------------------- worker side

_WORKER_CMD = "import sys; from marta.reporting.video import _worker_main; sys.exit(_worker_main())"


def _worker_main() -> int:
    """Render the frames of a job folder to stdout as raw RGB (child process entry point).

    Runs with ``MUJOCO_GL`` already set by the parent. ``sys.argv[1]`` is the job folder with
    ``model.mjb``, ``qpos.npy`` (one row per frame) and ``job.json``.
    """
    try:
        import mujoco
    except Exception as exc:  # a MUJOCO_GL naming an absent library fails here
        print(
            f"cannot import mujoco with MUJOCO_GL={os.environ.get('MUJOCO_GL')}: {exc!r}",
            file=sys.stderr,
        )
        return _GL_FAILED

    job = Path(sys.argv[1])
    spec = json.loads((job / "job.json").read_text())
    model = mujoco.MjModel.from_binary_path(str(job / "model.mjb"))
    frames = np.load(job / "qpos.npy", allow_pickle=False)
    width, height = int(spec["width"]), int(spec["height"])
    # The offscreen buffer must be at least the frame size; the model copy is ours to edit.
    model.vis.global_.offwidth = max(model.vis.global_.offwidth, width)
    model.vis.global_.offheight = max(model.vis.global_.offheight, height)
    try:
        renderer = mujoco.Renderer(model, height=height, width=width)
    except Exception as exc:  # any GL failure means "no GL here"
        print(f"cannot open an offscreen GL context: {exc!r}", file=sys.stderr)
        return _GL_FAILED
    try:
        renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
        renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
        data = mujoco.MjData(model)
        body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, spec["track_body"])
        if body < 0:
            body = 1 if model.nbody > 1 else 0
        cam = mujoco.MjvCamera()
        cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        cam.distance = float(spec["distance"])
        cam.azimuth = float(spec["azimuth"])
        cam.elevation = float(spec["elevation"])
        out = sys.stdout.buffer
        look_z = None
        for row in frames:
            data.qpos[:] = row
            mujoco.mj_forward(model, data)
            pos = data.xpos[body]
            if look_z is None:
                # A fixed look-at height keeps the horizon still while the pelvis bobs, and
                # still frames a fallen robot.
                look_z = 0.8 * float(pos[2])
            cam.lookat[:] = (pos[0], pos[1], look_z)
            renderer.update_scene(data, camera=cam)
            out.write(renderer.render().tobytes())
        out.flush()
    except BrokenPipeError:
        # The parent stopped reading (it failed or was interrupted): nothing left to do.
        return 1
    finally:
        renderer.close()
    return 0
