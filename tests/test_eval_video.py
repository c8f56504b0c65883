"""eval.py --video and --backend gymnasium on CPU, with untrained Fetch checkpoints (T = 5).

The run directories are built without training: a fresh TrainState saved with the
run's checkpoint writer beside a matching config.json. Rendering is tested on host
trajectories from CPU MuJoCo, and once through the CLI, whose MJX unroll is the
only MJX compile here (~50 s on 2 cores cold, cached in .jax_cache after). No test
is skipped when the OpenGL backend is missing: they fail with the renderer's error.
"""

from __future__ import annotations

import contextlib
import importlib.util
import io
import json
import subprocess
import sys
import warnings
from pathlib import Path

import imageio.v3 as iio
import jax
import mujoco
import numpy as np
import pytest

from ddpg_jax import evaluation, reference_eval, trained, video
from ddpg_jax import run as run_lib
from ddpg_jax import spec as spec_lib
from ddpg_jax.checkpoint import Checkpointer
from ddpg_jax.training import init_train_state

ROOT = Path(__file__).resolve().parents[1]
T = 5
SIZE = (72, 40)  # width, height: even, not multiples of 16 (no rescaling for H.264)


def _load(name: str, path: Path):
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


eval_cli = _load("eval_cli_video", ROOT / "eval.py")


def evaluate(*args) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = eval_cli.main([str(a) for a in args])
    return code, out.getvalue(), err.getvalue()


def _fails(args, message):
    code, _, err = evaluate(*args)
    assert code != 0
    assert err.count("\n") == 1 and err.startswith("error: ") and message in err, err


def make_fetch_run(run_dir: Path, **env_options) -> Path:
    """A Fetch run dir holding an untrained checkpoint (epoch 1), as train.py writes it."""
    setup = run_lib.plan_run(
        dict(
            env="fetch",
            episode_length=T,
            hidden_sizes=(16, 16),
            num_envs=2,
            batch_size=8,
            buffer_size=100,
            n_cycles=1,
            n_batches=1,
            n_test_rollouts=2,
            allow_slow_cpu=True,
            run_dir=str(run_dir),
            jax_cache_dir="none",
            **env_options,
        )
    )
    env = spec_lib.make_env(setup.spec)
    run_lib._write_new_config(setup, env)
    ts = init_train_state(jax.random.PRNGKey(0), env, setup.spec.ddpg)
    with Checkpointer(run_dir / "checkpoints") as checkpointer:
        checkpointer.save(1, ts, {"epoch": 1, "env_steps": 0, "wall_time": 0.0}, save_buffer=False)
    return run_dir


@pytest.fixture(scope="module")
def s1_run(tmp_path_factory) -> Path:
    return make_fetch_run(tmp_path_factory.mktemp("video") / "s1-run", scenario="s1")


def host_recording(model, episodes: int = 2, frames: int = 3) -> video.Recording:
    """Frames straight from CPU MuJoCo: the arm driven by random controls, the target moved."""
    rng = np.random.default_rng(0)
    data = mujoco.MjData(model)
    qpos, mocap_pos, mocap_quat = [], [], []
    for _ in range(episodes):
        mujoco.mj_resetData(model, data)
        ep = ([], [], [])
        for _ in range(frames):
            data.ctrl[:] = rng.uniform(-1, 1, model.nu)
            data.mocap_pos[:] += rng.normal(0, 0.05, data.mocap_pos.shape)
            mujoco.mj_step(model, data, nstep=8)
            for store, value in zip(ep, (data.qpos, data.mocap_pos, data.mocap_quat), strict=True):
                store.append(value.copy())
        qpos.append(ep[0])
        mocap_pos.append(ep[1])
        mocap_quat.append(ep[2])
    return video.Recording(
        qpos=np.array(qpos),
        mocap_pos=np.array(mocap_pos),
        mocap_quat=np.array(mocap_quat),
        outcomes=("success", "collided")[:episodes],
        distance=np.full((episodes, frames), 0.1),
    )


@pytest.fixture(scope="module")
def fetch_model():
    from mjx_fetch import EnvConfig, FetchPickAndPlace

    return FetchPickAndPlace(EnvConfig(scenario="s2", episode_length=T)).mj_model


def read_frames(path: Path) -> list[np.ndarray]:
    with video.quiet_fork_warning():  # imageio's mp4 reader forks ffmpeg
        return list(iio.imiter(path))


def count_frames(path: Path) -> int:
    return len(read_frames(path))


# ------------------------------------------------------------ rendering


def test_host_trajectory_renders_to_mp4_and_gif(fetch_model, tmp_path):
    recording = host_recording(fetch_model)
    width, height = SIZE
    frames = list(video.render_frames(fetch_model, recording, height=height, width=width))
    assert (
        len(frames) == 6 and frames[0].shape == (height, width, 3) and frames[0].dtype == np.uint8
    )
    assert all(f.std() > 5 for f in frames)  # a scene, not a blank buffer
    plain = list(
        video.render_frames(fetch_model, recording, height=height, width=width, overlay=False)
    )
    assert not np.array_equal(plain[0], frames[0])  # the text is drawn
    assert not np.array_equal(plain[0], plain[2])  # the arm moved between frames
    for suffix in (".mp4", ".gif"):
        path = tmp_path / f"host{suffix}"
        assert video.write_video(path, iter(frames), fps=25.0) == 6
        assert count_frames(path) == 6
        back = read_frames(path)[0]
        assert back.shape[:2] == (height, width)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["host.gif", "host.mp4"]  # no temp files


def test_outcome_names_partition_like_table_one():
    names = video.outcome_names([1, 0, 0, 1], [0, 1, 0, 1])
    assert names == ("success", "collided", "failed_to_reach", "success")


def test_mp4_falls_back_to_gif_without_ffmpeg(monkeypatch, tmp_path):
    assert video.mp4_available()  # the setup installs imageio-ffmpeg
    monkeypatch.setattr(video, "mp4_available", lambda: False)
    path, notice = video.video_path(tmp_path / "v.mp4")
    assert path == tmp_path / "v.gif" and "imageio-ffmpeg" in notice


def test_quiet_fork_warning_silences_jaxs_fork_warning_and_nothing_else():
    jax.devices()  # JAX installs its os.fork() warning with its backend

    def fork_then_exec():  # a preexec_fn makes subprocess fork in Python, as imageio-ffmpeg's does
        subprocess.run([sys.executable, "-c", "pass"], preexec_fn=lambda: None, check=True)

    with warnings.catch_warnings(record=True) as loud:
        warnings.simplefilter("always")
        fork_then_exec()
    assert any("os.fork() was called" in str(w.message) for w in loud)
    with warnings.catch_warnings(record=True) as quiet:
        warnings.simplefilter("always")
        with video.quiet_fork_warning():
            fork_then_exec()
            np.array([np.nan]).astype(np.uint8)
    assert [str(w.message) for w in quiet] == ["invalid value encountered in cast"]


def test_gl_backend_is_found():
    assert video.select_gl_backend() in ("egl", "osmesa", "glfw", "glx")


# ------------------------------------------------------------ the CLI


@pytest.mark.slow
def test_video_cli_writes_episodes_times_t_plus_one_frames(s1_run, tmp_path):
    out = tmp_path / "out.mp4"
    before = sorted(p.name for p in s1_run.rglob("*"))
    code, stdout, err = evaluate(
        "--run", s1_run, "--video", out, "--video-episodes", 2, "--video-size", "64x48"
    )
    assert code == 0, err
    assert count_frames(out) == 2 * (T + 1)
    assert f"2 episodes x {T + 1} frames at 25 fps" in stdout
    assert sorted(p.name for p in s1_run.rglob("*")) == before  # the run dir is left alone


def test_video_failures_are_one_line(s1_run, tmp_path, monkeypatch):
    _fails(["--run", s1_run, "--video", tmp_path / "v.avi"], "write .mp4 or .gif")
    _fails(["--run", s1_run, "--run", s1_run, "--video", tmp_path / "v.mp4"], "takes one --run")
    _fails(["--run", s1_run, "--video", tmp_path / "v.mp4", "--video-size", "big"], "--video-size")
    odd = ["--run", s1_run, "--video", tmp_path / "v.mp4", "--video-size", "161x120"]
    _fails(odd, "an .mp4 needs an even width and height")
    _fails(["--run", s1_run, "--video", tmp_path / "v.gif", "--video-size", "0x10"], "positive")
    _fails(["--run", s1_run, "--video", tmp_path / "v.mp4", "--video-episodes", 0], "positive")
    _fails(["--run", tmp_path / "nope", "--video", tmp_path / "v.mp4"], "no such run directory")
    monkeypatch.setattr(video, "_probe", lambda name: f"no {name} here")
    video.select_gl_backend.cache_clear()
    try:
        _fails(["--run", s1_run, "--video", tmp_path / "v.mp4"], "no OpenGL backend")
    finally:
        video.select_gl_backend.cache_clear()
    assert not list(tmp_path.iterdir())


# ------------------------------------------------------------ the reference


def test_gymnasium_backend_runs_an_s1_policy(s1_run):
    code, out, err = evaluate(
        "--run", s1_run, "--backend", "gymnasium", "--episodes", 2, "--no-mjx"
    )
    assert code == 0, err
    record = json.loads((s1_run / "eval_gymnasium.json").read_text())
    for key in ("run_dir", "checkpoint_epoch", "episodes", "seed", "gymnasium", "mjx"):
        assert key in record, key
    reference = record["gymnasium"]
    for key in ("success", "failed_to_reach", "episodes", "mean_final_distance", "episodes_per_s"):
        assert key in reference, key
    assert reference["episodes"] == 2 and reference["env_id"] == "FetchPickAndPlace-v4"
    assert reference["success"]["count"] + reference["failed_to_reach"]["count"] == 2
    low, high = reference["success"]["ci95"]
    assert 0 <= low <= reference["success"]["percent"] <= high <= 100
    assert record["mjx"] is None and reference["mean_final_distance"] > 0
    assert "| s1-run | Gymnasium FetchPickAndPlace-v4 | 1 | 2 |" in out


def test_gymnasium_backend_reuses_a_matching_mjx_evaluation(s1_run):
    # An eval.json of the same checkpoint, episodes and seed (as eval.py writes it) is reused.
    table = evaluation.outcome_table({"is_success": np.array([1.0, 0.0])}, has_obstacle=False)
    mjx = {**table, "checkpoint_epoch": 1, "episodes": 2, "seed": 0, "mean_final_distance": 0.2}
    (s1_run / "eval.json").write_text(json.dumps(mjx))
    try:
        record = reference_eval.evaluate_run_reference(s1_run, 2, seed=0, write=False)
    finally:
        (s1_run / "eval.json").unlink()
    assert record["mjx"]["source"] == "eval.json" and record["mjx"]["success"]["count"] == 1
    assert record["success_difference_points"] == pytest.approx(
        record["gymnasium"]["success"]["percent"] - 50.0
    )
    assert "| s1-run | MJX | 1 | 2 | 50.000" in reference_eval.markdown_table(record)


def test_gymnasium_backend_loads_the_policy_once_and_keeps_another_evaluations_eval_json(
    s1_run, monkeypatch
):
    # No eval.json: the MJX side evaluates the policy the reference side loaded.
    loads, real_load_policy = [], trained.load_policy
    monkeypatch.setattr(
        trained, "load_policy", lambda *a, **k: loads.append(a) or real_load_policy(*a, **k)
    )
    table = evaluation.outcome_table({"is_success": np.array([1.0, 1.0])}, has_obstacle=False)
    fake = {**table, "episodes": 2, "seed": 0, "mean_final_distance": 0.01, "episodes_per_s": 1.0}
    monkeypatch.setattr(evaluation, "evaluate_policy", lambda policy, *a, **k: fake)
    try:
        record = reference_eval.evaluate_run_reference(s1_run, 2, seed=0)
        written = json.loads((s1_run / "eval.json").read_text())
        # A run's eval.json of another evaluation (Table I's 10^5 episodes, say) is kept.
        table_i = json.dumps({**written, "episodes": 100000}) + "\n"
        (s1_run / "eval.json").write_text(table_i)
        again = reference_eval.evaluate_run_reference(s1_run, 2, seed=0)
        kept = (s1_run / "eval.json").read_text()
        # write=False writes nothing, eval.json included
        (s1_run / "eval.json").unlink()
        reference_eval.evaluate_run_reference(s1_run, 2, seed=0, write=False)
        unwritten = not (s1_run / "eval.json").exists()
    finally:
        for name in ("eval.json", "eval.md", "eval_gymnasium.json"):
            (s1_run / name).unlink(missing_ok=True)
    assert len(loads) == 3  # once a call
    assert record["mjx"]["source"] == "evaluated" and record["mjx"]["success"]["count"] == 2
    assert written["checkpoint_epoch"] == 1 and written["success"]["count"] == 2
    assert again["mjx"]["source"] == "evaluated" and kept == table_i
    assert unwritten


def test_gymnasium_backend_refuses_s2_and_5d_runs(tmp_path):
    s2 = make_fetch_run(tmp_path / "s2-run", scenario="s2")
    _fails(["--run", s2, "--backend", "gymnasium", "--episodes", 2], "S1 policies only")
    fingers = make_fetch_run(tmp_path / "fingers-run", scenario="s1", action_mode="fingers")
    _fails(["--run", fingers, "--backend", "gymnasium", "--episodes", 2], "4-D actions")
    assert not (s2 / "eval_gymnasium.json").exists()
