"""Tests of marta.reporting: figures, HTML report, comparison tables and video."""

from __future__ import annotations

import csv
import json
import os
import shutil
import subprocess
import sys
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import unquote, urlparse

import numpy as np
import pytest
from matplotlib.image import imread

from marta.errors import MartaInputError
from marta.reporting import html as report_html
from marta.reporting import plots, video
from marta.rundir import HISTORY_COLUMNS, RunDir, read_history

GENES = ("T", "D_plus", "A_plvP", "O_plvP", "A_plvR", "t2_plvR", "C_knP", "O_knP", "t2_knP")
JOINTS = (
    ["waist_yaw", "waist_roll", "waist_pitch"]
    + [
        f"{s}_{j}"
        for s in ("left", "right")
        for j in (
            "hip_yaw",
            "hip_roll",
            "hip_pitch",
            "knee_pitch",
            "ankle_pitch",
            "ankle_roll",
            "toe_pitch",
        )
    ]
    + [
        f"{s}_{j}"
        for s in ("left", "right")
        for j in ("shoulder_pitch", "shoulder_roll", "elbow_pitch")
    ]
    + ["neck_yaw", "head_pitch"]
)

# A small stick humanoid: pelvis on a free joint, a trunk, two 3-hinge legs with box feet, on
# a checkered floor. Enough to exercise tracking, foot positions and rendering.
TINY_MJCF = """
<mujoco model="tiny">
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1=".2 .3 .4" rgb2=".3 .4 .5"
             width="256" height="256"/>
    <material name="grid" texture="grid" texrepeat="8 8"/>
  </asset>
  <worldbody>
    <light pos="0 0 3" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="20 20 .1" material="grid"/>
    <body name="pelvis" pos="0 0 0.55">
      <freejoint/>
      <geom type="box" size=".06 .1 .05" rgba=".8 .6 .2 1"/>
      <body name="chest" pos="0 0 .2">
        <geom type="box" size=".07 .12 .15" rgba=".7 .7 .75 1"/>
        <body name="head" pos="0 0 .22"><geom type="sphere" size=".07" rgba=".9 .8 .7 1"/></body>
      </body>
      <body name="left_thigh" pos="0 .06 -.05">
        <joint name="left_hip_pitch" axis="0 -1 0"/>
        <geom type="capsule" fromto="0 0 0 0 0 -.22" size=".03"/>
        <body name="left_shin" pos="0 0 -.22">
          <joint name="left_knee_pitch" axis="0 -1 0"/>
          <geom type="capsule" fromto="0 0 0 0 0 -.22" size=".025"/>
          <body name="left_foot" pos="0 0 -.24">
            <joint name="left_ankle_pitch" axis="0 -1 0"/>
            <geom type="box" size=".075 .04 .01" pos=".02 0 0" rgba=".2 .4 .9 1"/>
          </body>
        </body>
      </body>
      <body name="right_thigh" pos="0 -.06 -.05">
        <joint name="right_hip_pitch" axis="0 -1 0"/>
        <geom type="capsule" fromto="0 0 0 0 0 -.22" size=".03"/>
        <body name="right_shin" pos="0 0 -.22">
          <joint name="right_knee_pitch" axis="0 -1 0"/>
          <geom type="capsule" fromto="0 0 0 0 0 -.22" size=".025"/>
          <body name="right_foot" pos="0 0 -.24">
            <joint name="right_ankle_pitch" axis="0 -1 0"/>
            <geom type="box" size=".075 .04 .01" pos=".02 0 0" rgba=".9 .3 .2 1"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
"""

N_SAMPLES = 300  # 3 s at 100 Hz
CTRL_DT = 0.01


def make_trial_log(n: int = N_SAMPLES) -> dict[str, np.ndarray]:
    """Kinematically 'walk' the tiny model forward and log it like rollout does."""
    import mujoco

    model = mujoco.MjModel.from_xml_string(TINY_MJCF)
    data = mujoco.MjData(model)
    t = np.arange(n) * CTRL_DT
    phase = 2 * np.pi * t / 0.8
    qpos = np.zeros((n, model.nq))
    qpos[:, 0] = 0.3 * t
    qpos[:, 1] = 0.02 * np.sin(phase / 2)
    qpos[:, 2] = 0.55 + 0.01 * np.cos(phase)
    qpos[:, 3] = 1.0
    swing = 0.3 * np.sin(phase)
    qpos[:, 7], qpos[:, 10] = swing, -swing
    qpos[:, 8] = -0.4 * np.clip(np.sin(phase), 0, None)
    qpos[:, 11] = -0.4 * np.clip(-np.sin(phase), 0, None)
    foot_ids = [
        mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"{s}_foot") for s in ("left", "right")
    ]
    foot_pos = np.zeros((n, 2, 3))
    for i in range(n):
        data.qpos[:] = qpos[i]
        mujoco.mj_kinematics(model, data)
        foot_pos[i] = data.xpos[foot_ids]
    rng = np.random.default_rng(0)
    targets = 0.3 * np.sin(phase[:, None] + np.arange(len(JOINTS))[None, :])
    q = np.roll(targets, 3, axis=0) + 0.01 * rng.standard_normal(targets.shape)
    waist_target = np.zeros((n, 3))
    waist_q = 0.03 * np.exp(-t)[:, None] * np.array([1.0, -0.5, 0.8])
    return {
        "t": t,
        "qpos": qpos,
        "foot_pos": foot_pos,
        "ref_xy": foot_pos[:, :, :2].mean(axis=1),
        "trunk_rpy": 0.02 * rng.standard_normal((n, 3)),
        "tilt_deg": np.abs(np.degrees(0.02 * rng.standard_normal(n))),
        "waist_q": waist_q,
        "waist_target": waist_target,
        "q": q,
        "targets": targets,
        "joint_names": np.array(JOINTS),
    }


def make_run_dir(
    path: Path, *, seed: int = 100, optimizer: str = "ga", log: bool = True, generations: int = 12
) -> Path:
    """A synthetic but well-formed run directory (the `marta.rundir` format)."""
    path.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    config = {
        "experiment": "EXP-05",
        "optimizer": optimizer,
        "fitness": "FF4",
        "population": 20,
        "generations": generations,
        "trials": 3,
        "seconds": 35.0,
        "seed": seed,
        "ga": {"crossover": 0.9, "mutation": 0.3},
        "notes": "<script>alert(1)</script> & more",
        "versions": {
            "marta": "0.1.0",
            "mujoco": "4.0.1",
            "numpy": np.__version__,
            "python": "3.11",
        },
    }
    (path / "config.json").write_text(json.dumps(config))
    with (path / "history.csv").open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(HISTORY_COLUMNS)
        best = 0.0
        for g in range(generations):
            mean = 2.0 * (1 - np.exp(-g / 4)) + 0.1 * rng.standard_normal()
            best = max(best, mean + 1.0 + 0.2 * rng.random())
            w.writerow(
                [
                    g,
                    20 * (g + 1),
                    2100.0 * (g + 1),
                    30.0 * (g + 1),
                    best,
                    mean,
                    0.4 + 0.1 * rng.random(),
                    best * 1.5,
                    20 + g,
                ]
            )
    genome = dict(zip(GENES, (0.8, 0.1, -0.2, 0.05, 0.3, -0.5, 0.4, -0.3, 0.9), strict=True))
    trials = [
        {
            "seed": 1000 + k,
            "dx_m": 3.0 + k,
            "dy_m": 0.1 * k,
            "time_s": 35.0 - 5 * k,
            "fell": k == 2,
            "fitness": {f"FF{i}": 1.0 + i + k for i in range(1, 5)},
            "perturbation": {
                "joint_noise_rad": 0.01,
                "friction_scale": 0.9 + 0.1 * k,
                "servo_gain_scale": 1.0,
                "imu_noise_deg": 0.5,
            },
        }
        for k in range(3)
    ]
    best_json = {
        "genome": genome,
        "fitness": float(best),
        "experiment": "EXP-05",
        "trials": trials,
        "note": "<script>alert(1)</script>",
    }
    (path / "best.json").write_text(json.dumps(best_json))
    (path / "status.json").write_text(json.dumps({"state": "complete", "generation": generations}))
    with (path / "evaluations.csv").open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["generation", "genome_id", *GENES, "fitness", "status", "dx_m_0", "time_s_0"])
        for i in range(40):
            w.writerow(
                [
                    i // 20,
                    i,
                    *rng.random(9),
                    rng.random(),
                    "ok" if i % 5 else "fell",
                    rng.random(),
                    35.0,
                ]
            )
    if log:
        np.savez(path / "best_trial.npz", **make_trial_log())
    return path


@pytest.fixture(scope="module")
def trial_log() -> dict[str, np.ndarray]:
    return make_trial_log()


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory) -> Path:
    return make_run_dir(tmp_path_factory.mktemp("run") / "exp05-ga-100")


@pytest.fixture(scope="module")
def report_path(run_dir: Path) -> Path:
    # A stand-in video so the report embeds it (the real render is tested on its own).
    (run_dir / "best.mp4").write_bytes(b"\x00" * 64)
    return report_html.write_report(run_dir)


def distinct_colours(img: np.ndarray) -> int:
    """Number of distinct RGB colours (packed into one int: np.unique on rows is slow)."""
    rgb = img[..., :3]
    if rgb.dtype != np.uint8:
        rgb = np.round(rgb * 255).astype(np.uint8)
    packed = rgb[..., 0].astype(np.int32) << 16 | rgb[..., 1].astype(np.int32) << 8 | rgb[..., 2]
    return int(np.unique(packed).size)


def png_shape(path: Path) -> tuple[int, int]:
    img = imread(path)
    return img.shape[0], img.shape[1]


# --------------------------------------------------------------------------- loaders


def test_load_trial_log_roundtrip_and_validation(tmp_path, trial_log):
    good = tmp_path / "log.npz"
    np.savez(good, **trial_log)
    log = plots.load_trial_log(good)
    assert log["qpos"].shape == trial_log["qpos"].shape
    assert log["joint_names"].tolist() == list(JOINTS)

    partial = dict(trial_log)
    del partial["waist_q"]
    np.savez(tmp_path / "missing.npz", **partial)
    with pytest.raises(MartaInputError, match="waist_q"):
        plots.load_trial_log(tmp_path / "missing.npz")

    bad = dict(trial_log, foot_pos=trial_log["foot_pos"][:, 0])
    np.savez(tmp_path / "shape.npz", **bad)
    with pytest.raises(MartaInputError, match="foot_pos"):
        plots.load_trial_log(tmp_path / "shape.npz")

    # An object array would need unpickling: it must be refused, not executed.
    np.savez(tmp_path / "obj.npz", **dict(trial_log, joint_names=np.array([{}], dtype=object)))
    with pytest.raises(MartaInputError):
        plots.load_trial_log(tmp_path / "obj.npz")

    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    with pytest.raises(MartaInputError):
        plots.load_trial_log(tmp_path / "junk.npz")
    with pytest.raises(MartaInputError, match="no such file"):
        plots.load_trial_log(tmp_path / "absent.npz")


def test_trial_log_needs_every_rollout_key(tmp_path, trial_log):
    from marta.rollout import TRIAL_LOG_KEYS

    assert set(TRIAL_LOG_KEYS) <= set(trial_log)
    np.savez(tmp_path / "no_tilt.npz", **{k: v for k, v in trial_log.items() if k != "tilt_deg"})
    with pytest.raises(MartaInputError, match="tilt_deg"):
        plots.load_trial_log(tmp_path / "no_tilt.npz")


# --------------------------------------------------------------------------- plots


@pytest.mark.slow
def test_plots_come_out_with_their_pixel_size(tmp_path, run_dir, trial_log):
    history = read_history(run_dir / "history.csv")
    outputs = {
        plots.plot_fitness_history(history, tmp_path / "history.png"): (450, 900),
        plots.plot_foot_trajectories(trial_log, tmp_path / "feet.png"): (700, 1000),
        plots.plot_waist_angles(trial_log, tmp_path / "waist.png"): (700, 1000),
        plots.plot_joint_tracking(trial_log, tmp_path / "joints.png"): (
            int(round(100 * (0.6 + 2.1 * 5))),
            1200,
        ),
        plots.plot_run_comparison([("a", history), ("b", history)], tmp_path / "cmp.png"): (
            550,
            1000,
        ),
    }
    for path, shape in outputs.items():
        assert path.is_file() and path.stat().st_size > 10_000, path
        assert png_shape(path) == shape, path
        # Non-trivial content: many distinct colours, not a blank canvas.
        assert distinct_colours(imread(path)) > 50, path
    assert not list(tmp_path.glob(".*partial*"))


def test_joint_tracking_rejects_unknown_joints(tmp_path, trial_log):
    with pytest.raises(MartaInputError):
        plots.plot_joint_tracking(trial_log, tmp_path / "x.png", joints=["nope"])


def test_plots_leave_pyplot_alone():
    import matplotlib

    backend = matplotlib.get_backend()
    code = (
        "import sys, matplotlib; import marta.reporting.plots; "
        "sys.exit('matplotlib.pyplot' in sys.modules)"
    )
    assert subprocess.run([sys.executable, "-c", code], check=False).returncode == 0
    assert matplotlib.get_backend() == backend


# --------------------------------------------------------------------------- HTML


class _Refs(HTMLParser):
    def __init__(self) -> None:
        super().__init__()
        self.refs: list[tuple[str, str]] = []
        self.tags: list[str] = []
        self.text: list[str] = []

    def handle_starttag(self, tag, attrs):
        self.tags.append(tag)
        for key, value in attrs:
            if key in ("src", "href") and value:
                self.refs.append((tag, value))

    def handle_data(self, data):
        self.text.append(data)


@pytest.mark.slow
def test_report_parses_and_every_reference_exists(report_path, run_dir):
    assert report_path == run_dir / "report.html"
    parser = _Refs()
    parser.feed(report_path.read_text(encoding="utf-8"))
    parser.close()
    assert "script" not in parser.tags  # the injected <script> in best.json stays text
    kinds = {tag for tag, _ in parser.refs}
    assert {"img", "video", "a"} <= kinds
    srcs = [ref for tag, ref in parser.refs if tag == "img"]
    assert {
        "figures/history.png",
        "figures/feet.png",
        "figures/waist.png",
        "figures/joints.png",
    } <= set(srcs)
    for _, ref in parser.refs:
        url = urlparse(ref)
        assert not url.scheme and not url.netloc, f"non-relative link {ref}"
        assert not ref.startswith("/"), ref
        assert (run_dir / unquote(url.path)).is_file(), ref
    text = "".join(parser.text)
    assert "<script>alert(1)</script> & more" in text  # shown as text, never run
    for needle in (
        "EXP-05",
        "D_plus",
        "O_knP",
        "friction ×",
        "IMU noise [deg]",
        "mujoco",
        "4.0.1",
        "FF4",
    ):
        assert needle in text, needle


def test_report_without_log_or_video(tmp_path):
    run = make_run_dir(tmp_path / "bare", log=False, generations=1)
    page = report_html.write_report(run).read_text()
    assert "No trial log" in page and "No video" in page
    assert (run / "figures" / "history.png").is_file()


def test_not_a_run_dir(tmp_path):
    with pytest.raises(MartaInputError, match="not a run directory"):
        report_html.write_report(tmp_path)
    (tmp_path / "history.csv").write_text(",".join(HISTORY_COLUMNS) + "\n")
    with pytest.raises(MartaInputError, match="best.json"):
        report_html.write_report(tmp_path)
    with pytest.raises(MartaInputError):
        report_html.compare_runs([tmp_path / "nope"])


def _chromium() -> str | None:
    for name in ("chromium", "chromium-browser", "google-chrome"):
        found = shutil.which(name)
        if found:
            return found
    return "/usr/bin/chromium" if Path("/usr/bin/chromium").exists() else None


@pytest.mark.slow
def test_report_screenshot_is_not_blank(report_path, tmp_path):
    browser = _chromium()
    if browser is None:
        pytest.skip("chromium is not installed (apt-get install chromium)")
    shot = tmp_path / "shot.png"
    cmd = [
        browser,
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--no-first-run",
        "--hide-scrollbars",
        f"--user-data-dir={tmp_path / 'profile'}",
        "--window-size=1280,2000",
        f"--screenshot={shot}",
        report_path.resolve().as_uri(),
    ]
    proc = subprocess.run(cmd, capture_output=True, timeout=90, check=False)
    assert shot.is_file(), proc.stderr.decode(errors="replace")[-2000:]
    img = imread(shot)[..., :3]
    assert img.shape[:2] == (2000, 1280)
    colours = distinct_colours(img)
    assert colours > 200, colours
    assert (img < 0.9).mean() > 0.02  # text and figures, not a white page


# --------------------------------------------------------------------------- comparison


def test_compare_runs_table_and_files(tmp_path):
    a = make_run_dir(tmp_path / "a", seed=100, optimizer="ga", log=False)
    b = make_run_dir(tmp_path / "b", seed=101, optimizer="cma", log=False, generations=8)
    table, rows = report_html.compare_runs([a, b])
    lines = table.strip().splitlines()
    assert lines[0] == (
        "| experiment | optimizer | seed | evaluations | best fitness | best dx [m] | time up [s] |"
    )
    assert len(lines) == 4
    assert "| EXP-05 | ga | 100 | 240 |" in lines[2]
    assert "| EXP-05 | cma | 101 | 160 |" in lines[3]
    assert [r["seed"] for r in rows] == [100, 101]
    assert rows[0]["best_dx_m"] == pytest.approx(4.0)  # mean of 3, 4, 5
    assert rows[0]["time_up_s"] == pytest.approx(30.0)
    json.dumps(rows, allow_nan=False)

    paths = report_html.write_comparison([a, b], tmp_path / "cmp")
    assert paths["md"].read_text() == table
    assert json.loads(paths["json"].read_text()) == rows
    assert png_shape(paths["png"]) == (550, 1000)


# --------------------------------------------------------------------------- video


def test_frame_indices_resample_by_time():
    t = np.arange(3500) * 0.01  # 0 .. 34.99 s at 100 Hz
    idx = video.frame_indices(t, 30)
    assert idx.size == 1050  # 35 s of video
    assert idx[0] == 0 and idx[1] == 3 and idx[3] == 10  # 1/30 s -> sample 3, 0.1 s -> 10
    assert np.all(t[idx] <= np.arange(idx.size) / 30 + 1e-9)
    assert np.all(np.diff(idx) >= 0)
    assert video.frame_indices(np.array([2.0]), 30).tolist() == [0]
    with pytest.raises(MartaInputError):
        video.frame_indices(np.array([1.0, 0.5]), 30)


@pytest.fixture(scope="module")
def gl_backend() -> str:
    try:
        return video.ensure_gl()
    except video.RenderUnavailable as exc:
        pytest.skip(f"no offscreen OpenGL: {exc}")


@pytest.mark.slow
def test_video_frame_count_and_duration(tmp_path, trial_log, gl_backend):
    import imageio_ffmpeg
    import mujoco

    model = mujoco.MjModel.from_xml_string(TINY_MJCF)
    seen: list[tuple[float, int]] = []

    def mark(frame, t, i):
        seen.append((t, i))
        frame[-10:, -10:] = 255  # a callable overlay may draw in place

    out = video.render_video(
        model,
        trial_log["qpos"],
        trial_log["t"],
        tmp_path / "sub" / "best.mp4",
        width=320,
        height=240,
        dx=trial_log["ref_xy"][:, 0],
        label="EXP-05",
        overlay=mark,
    )
    expected = int(np.floor(trial_log["t"][-1] * 30 + 1e-6)) + 1  # 90 for 0..2.99 s
    n_frames, seconds = imageio_ffmpeg.count_frames_and_secs(str(out))
    assert n_frames == expected == len(seen)
    assert seconds == pytest.approx(expected / 30, abs=0.05)
    assert seen[3] == (pytest.approx(0.1), 10)
    assert 1_000 < out.stat().st_size < 3_000_000
    assert not list(out.parent.glob(".*partial*"))

    import imageio.v3 as iio

    frame = iio.imread(out, index=45)
    assert frame.shape == (240, 320, 3)
    assert distinct_colours(frame // 8 * 8) > 20  # a scene, not a flat fill


def test_video_rejects_wrong_qpos(tmp_path, trial_log):
    import mujoco

    model = mujoco.MjModel.from_xml_string(TINY_MJCF)
    with pytest.raises(MartaInputError, match="qpos"):
        video.render_video(model, trial_log["qpos"][:, :5], trial_log["t"], tmp_path / "x.mp4")


def test_missing_gl_library_is_a_clear_error(tmp_path, trial_log, monkeypatch):
    import mujoco

    monkeypatch.setenv("MUJOCO_GL", "no-such-gl")
    model = mujoco.MjModel.from_xml_string(TINY_MJCF)
    with pytest.raises(video.RenderUnavailable, match="libegl1"):
        video.render_video(
            model,
            trial_log["qpos"][:5],
            trial_log["t"][:5],
            tmp_path / "x.mp4",
            width=64,
            height=48,
        )
    assert not (tmp_path / "x.mp4").exists()


@pytest.mark.slow
def test_render_trial_video_with_real_scene(tmp_path, gl_backend):
    scene = video.default_scene_path()
    if not scene.is_file():
        pytest.skip(f"{scene} does not exist yet")
    import mujoco

    model = mujoco.MjModel.from_xml_path(str(scene))
    n = 60
    qpos = np.tile(model.qpos0, (n, 1))
    qpos[:, 0] = np.linspace(0, 0.3, n)
    log = {"t": np.arange(n) * CTRL_DT, "qpos": qpos, "ref_xy": qpos[:, :2]}
    out = video.render_trial_video(log, tmp_path / "real.mp4", model=model, width=320, height=240)
    assert out.stat().st_size > 1_000


def test_ensure_gl_probes_in_order_and_explains_failure(monkeypatch):
    monkeypatch.delenv("MUJOCO_GL", raising=False)
    tried: list[str] = []

    def fake(backend: str) -> bool:
        tried.append(backend)
        return backend == "osmesa"

    monkeypatch.setattr(video, "_backend_works", fake)
    assert video.ensure_gl() == "osmesa"
    assert tried == ["egl", "osmesa"]
    monkeypatch.setattr(video, "_backend_works", lambda backend: False)
    with pytest.raises(video.RenderUnavailable, match="libosmesa6"):
        video.ensure_gl()
    monkeypatch.setenv("MUJOCO_GL", "egl")
    assert video.ensure_gl() == "egl"  # an explicit choice is respected, not probed


# --------------------------------------------------------------------------- run reader


def _dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def test_dead_running_run_shows_stopped(tmp_path):
    run = make_run_dir(tmp_path / "stale", log=False, generations=3)
    (run / "status.json").write_text(
        json.dumps({"state": "running", "generation": 2, "pid": _dead_pid()})
    )
    assert RunDir.read(run).state == "stopped"
    page = report_html.write_report(run).read_text()
    assert "stopped (generation 2)" in page and ">running" not in page


def test_compare_counts_only_committed_rows(tmp_path):
    run = make_run_dir(tmp_path / "cut", log=False, generations=8)
    # The checkpoint was written after generation 5: rows 6-8 are an interrupted generation.
    (run / "checkpoint.json").write_text(json.dumps({"history_rows": 5, "evaluation_rows": 30}))
    _, rows = report_html.compare_runs([run])
    assert rows[0]["generations"] == 5
    assert rows[0]["evaluations"] == 100  # history row 5, not row 8
    page = report_html.write_report(run).read_text()
    assert "30 genomes evaluated" in page


# --------------------------------------------------------------------------- OpenGL


def test_require_gl_is_one_line_with_the_install_line(monkeypatch):
    monkeypatch.delenv("MUJOCO_GL", raising=False)
    monkeypatch.setattr(video, "_backend_works", lambda backend: False)
    with pytest.raises(MartaInputError) as info:
        video.require_gl()
    msg = str(info.value)
    assert len(msg.splitlines()) == 1
    assert "apt-get install libegl1 libopengl0 libgl1-mesa-dri" in msg and "libosmesa6" in msg
    monkeypatch.setattr(video, "_backend_works", lambda backend: backend == "osmesa")
    video.require_gl()  # the second backend is enough


def test_require_gl_names_a_bad_mujoco_gl(monkeypatch):
    monkeypatch.setenv("MUJOCO_GL", "invalid")
    with pytest.raises(MartaInputError, match="MUJOCO_GL=invalid") as info:
        video.require_gl()
    assert len(str(info.value).splitlines()) == 1


def test_bad_mujoco_gl_does_not_break_importing_the_report_modules():
    code = (
        "import marta.reporting.video, marta.reporting.html, marta.reporting.plots, marta.progress"
    )
    env = {**os.environ, "MUJOCO_GL": "invalid"}
    proc = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, check=False)
    assert proc.returncode == 0, proc.stderr.decode()[-2000:]


def test_failed_encode_leaves_no_file(tmp_path, trial_log, monkeypatch):
    import imageio_ffmpeg
    import mujoco

    # A stand-in worker that streams black frames, so no OpenGL is needed ...
    monkeypatch.setattr(
        video,
        "_WORKER_CMD",
        "import sys\nw = sys.stdout.buffer\ntry:\n    while True: w.write(bytes(65536))\n"
        "except (BrokenPipeError, OSError):\n    pass",
    )
    monkeypatch.setenv("MUJOCO_GL", "egl")

    # ... and an ffmpeg that runs out of disk on the third frame.
    def full_disk(path, *args, **kwargs):
        Path(path).write_bytes(b"half a video")
        yield
        for _ in range(2):
            yield
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(imageio_ffmpeg, "write_frames", full_disk)
    model = mujoco.MjModel.from_xml_string(TINY_MJCF)
    out = tmp_path / "v" / "best.mp4"
    with pytest.raises(OSError, match="No space"):
        video.render_video(model, trial_log["qpos"], trial_log["t"], out, width=64, height=48)
    assert list(out.parent.iterdir()) == []
    out.write_bytes(b"the previous video")
    with pytest.raises(OSError, match="No space"):
        video.render_video(model, trial_log["qpos"], trial_log["t"], out, width=64, height=48)
    assert out.read_bytes() == b"the previous video"
    assert [p.name for p in out.parent.iterdir()] == ["best.mp4"]
