"""train.py end to end on CPU: files of a run, exact resume, clean failures, signals.

Most runs use the PointReach env (``--env point``) and call ``train.main`` in
this process (one JAX start-up; the persistent compilation cache in a tmp dir
makes repeated compiles cheap). The SIGINT test needs a subprocess; one smoke
test trains the real MJX Fetch env for one tiny epoch.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import importlib.util
import io
import json
import math
import os
import re
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import jax
import numpy as np
import pytest

from ddpg_jax import resources, trained
from ddpg_jax import run as run_lib
from ddpg_jax import spec as spec_lib
from ddpg_jax.checkpoint import Checkpointer
from ddpg_jax.config import default_config
from ddpg_jax.run_logging import TIMING_COLUMNS, read_metrics_csv

ROOT = Path(__file__).resolve().parents[1]
TRAIN_PY = ROOT / "train.py"

_spec = importlib.util.spec_from_file_location("train_cli", TRAIN_PY)
train_cli = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(train_cli)

POINT = [
    "--env", "point",
    "--hidden-sizes", "32", "32",
    "--num-envs", "8",
    "--n-cycles", "2",
    "--n-batches", "5",
    "--batch-size", "64",
    "--buffer-size", "2000",
    "--eval-episodes", "16",
]  # fmt: skip


@pytest.fixture(scope="session")
def jax_cache(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("jax_cache")


def cli(*args, cache: Path) -> tuple[int, str, str]:
    """train.main(args) in this process -> (exit code, stdout, stderr)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = train_cli.main([*map(str, args), "--jax-cache-dir", str(cache)])
    return code, out.getvalue(), err.getvalue()


def snapshot(path: Path) -> dict:
    """Every file under path with its size and mtime: what 'nothing overwritten' compares."""
    if not path.exists():
        return {}
    return {
        str(p.relative_to(path)): (p.stat().st_size, p.stat().st_mtime_ns)
        for p in sorted(path.rglob("*"))
        if p.is_file()
    }


def without_timing(rows: list[dict]) -> list[dict]:
    return [{k: v for k, v in row.items() if k not in TIMING_COLUMNS} for row in rows]


def cached_programs(cache: Path) -> set[str]:
    return {p.name for p in cache.iterdir() if p.name.startswith("jit_train_epoch")}


def checkpoint_epochs(run_dir: Path) -> list[int]:
    with Checkpointer(run_dir / "checkpoints") as ckpt:
        return ckpt.epochs()


def csv_epochs(run_dir: Path) -> list[int]:
    return [int(r["epoch"]) for r in read_metrics_csv(run_dir / "metrics.csv")]


def after_checkpoint(monkeypatch, epoch: int, then) -> None:
    """Runs ``then()`` as soon as the checkpoint of ``epoch`` is written."""
    save = Checkpointer.save

    def save_then(self, saved, *args, **kwargs):
        save(self, saved, *args, **kwargs)
        if saved == epoch:
            then()

    monkeypatch.setattr(Checkpointer, "save", save_then)


@pytest.fixture(scope="module")
def runs(tmp_path_factory, jax_cache) -> dict:
    """A straight 4-epoch run, and a 2-epoch run (files snapshotted) resumed to 4."""
    base = tmp_path_factory.mktemp("runs")
    straight, split = base / "straight", base / "split"
    result = {}
    start = time.perf_counter()
    result["straight"] = cli(
        *POINT, "--epochs", 4, "--save-buffer", "--run-dir", straight, cache=jax_cache
    )
    result["first"] = cli(
        *POINT, "--epochs", 2, "--save-buffer", "--run-dir", split, cache=jax_cache
    )
    result["first_rows"] = read_metrics_csv(split / "metrics.csv")
    result["first_config"] = json.loads((split / "config.json").read_text())
    result["first_checkpoints"] = checkpoint_epochs(split)
    result["first_tb"] = sorted(p.name for p in (split / "tb").iterdir())
    result["cache_before_resume"] = cached_programs(jax_cache)
    result["resumed"] = cli("--resume", split, "--epochs", 4, cache=jax_cache)
    result["cache_after_resume"] = cached_programs(jax_cache)
    result["seconds"] = time.perf_counter() - start
    result.update(straight_dir=straight, split_dir=split)
    return result


def test_short_run_writes_config_metrics_tensorboard_and_checkpoints(runs):
    code, out, err = runs["first"]
    assert code == 0, err
    assert "compiling the training epoch" in out
    epoch_lines = [line for line in out.splitlines() if line.startswith("epoch ")]
    assert len(epoch_lines) == 2 and "test " in epoch_lines[0] and "steps/s" in epoch_lines[0]

    config = runs["first_config"]
    assert config["spec"]["env"] == "point" and config["spec"]["epochs"] == 2
    assert config["spec"]["ddpg"]["num_envs"] == 8 and config["spec"]["ddpg"]["hidden_sizes"] == [
        32,
        32,
    ]
    assert config["env_sizes"] == {
        "observation_size": 2,
        "goal_size": 2,
        "action_size": 2,
        "episode_length": 16,
    }
    assert config["versions"]["jax"] and config["device"]["backend"] == "cpu"
    assert config["args"]["save_buffer"] is True

    rows = runs["first_rows"]
    assert [int(r["epoch"]) for r in rows] == [1, 2]
    assert int(rows[-1]["env_steps"]) == 2 * 2 * 8 * 16
    for column in ("wall_time", "env_steps_per_s", "loss/critic", "q/policy", "test/is_success",
                   "rollout/is_success", "health/dropped_episodes"):  # fmt: skip
        assert column in rows[0], column
    assert float(rows[0]["compile_seconds"]) > 0 and float(rows[1]["compile_seconds"]) == 0
    assert (
        float(rows[1]["wall_time"])
        > float(rows[0]["wall_time"])
        > float(rows[0]["compile_seconds"])
    )

    assert any(name.startswith("events.out.tfevents") for name in runs["first_tb"])
    assert runs["first_checkpoints"] == [1, 2]


def test_resume_continues_the_epoch_counter_and_appends_rows(runs):
    code, out, err = runs["resumed"]
    assert code == 0, err
    assert "restoring epoch 2" in out
    rows = read_metrics_csv(runs["split_dir"] / "metrics.csv")
    assert [int(r["epoch"]) for r in rows] == [1, 2, 3, 4]
    assert rows[:2] == runs["first_rows"]
    assert float(rows[2]["wall_time"]) > float(rows[1]["wall_time"])  # wall clock continues
    assert checkpoint_epochs(runs["split_dir"]) == [2, 3, 4]  # the last 3 kept
    config = json.loads((runs["split_dir"] / "config.json").read_text())
    assert config["spec"]["epochs"] == 4 and config["resumes"][0]["from_epoch"] == 2
    # The restored state lowers to the program of the fresh one: the JAX cache serves it.
    assert runs["cache_after_resume"] == runs["cache_before_resume"]


def test_resume_with_saved_buffer_reproduces_the_straight_run_exactly(runs):
    assert runs["straight"][0] == 0, runs["straight"][2]
    straight = read_metrics_csv(runs["straight_dir"] / "metrics.csv")
    resumed = read_metrics_csv(runs["split_dir"] / "metrics.csv")
    assert len(straight) == len(resumed) == 4
    assert without_timing(resumed) == without_timing(straight)  # bit-exact: floats are repr'd
    print(f"straight + split + resume: {runs['seconds']:.1f} s")


def test_resume_of_a_finished_run_trains_nothing(runs, jax_cache):
    before = snapshot(runs["split_dir"] / "checkpoints")
    code, out, _ = cli("--resume", runs["split_dir"], cache=jax_cache)
    assert code == 0 and "has trained 4 epochs: nothing to do" in out
    assert "holds epoch 4 (no epoch trained now)" in out
    code, out, _ = cli("--resume", runs["split_dir"], "--epochs", 2, cache=jax_cache)
    assert code == 0 and "has trained 4 epochs, more than --epochs 2: nothing to do" in out
    # The same run spelled two ways is one run.
    alias = runs["split_dir"].parent / ".." / runs["split_dir"].parent.name / runs["split_dir"].name
    code, out, err = cli("--resume", runs["split_dir"], "--run-dir", alias, cache=jax_cache)
    assert code == 0 and "has trained 4 epochs: nothing to do" in out, err
    assert snapshot(runs["split_dir"] / "checkpoints") == before


@pytest.mark.parametrize(
    "args, message",
    [
        (["--num-envs", "0"], "--num-envs: DDPGConfig.num_envs must be a positive int"),
        (["--polyak", "2"], "--polyak: DDPGConfig.polyak must be in [0, 1)"),
        (["--gamma", "1.5"], "--gamma"),
        (["--scenario", "s3"], "argument --scenario: invalid choice: 's3'"),
        (["--env", "fetch", "--c1", "-1"], "--c1: c1 must be finite and >= 0"),
        (["--env", "fetch", "--c-reach", "-1"], "--c-reach: c_reach must be finite and >= 0"),
        (["--c-reach", "0.5"], "--c-reach applies to --env fetch only"),
        (["--epochs", "0"], "--epochs must be a positive int"),
        (["--buffer-size", "8"], "--buffer-size: buffer_size: 8 transitions hold 0 episodes"),
        (["--scenario", "s2"], "--scenario applies to --env fetch only"),
        (["--buffer-size", "1e13"], "with this buffer at most"),
        (["--curriculum", "3"], "--curriculum: expected EPOCH[@TEST_SUCCESS]:NAME=VALUE"),
        (["--curriculum", "1:action-cost=x"], "--curriculum: expected EPOCH[@TEST_SUCCESS]:NAME"),
        (["--curriculum", "1@x:action-cost=1"], "--curriculum: expected EPOCH[@TEST_SUCCESS]:NAME"),
        (["--curriculum", "1@1.5:action-cost=1"], "waits for a test success in (0, 1], got 1.5"),
        (["--curriculum", "1@nan:action-cost=1"], "waits for a test success in (0, 1], got nan"),
        (["--curriculum", "1:action_cost=1,action-cost=2"], "action-cost given twice in one"),
        (["--curriculum", "1:action-cost=0"], "after epoch 1 changes nothing: the run already"),
        (["--curriculum", "1:collision-penalty=3"], "of --env point may set --action-cost, got"),
        (["--epochs", "2", "--curriculum", "2:action-cost=1"], "after an epoch in [1, 2)"),
        (["--curriculum", "1:action-cost=-1"], "the stage after epoch 1: --action-cost must be"),
        (["--action-cost", "-1"], "--action-cost must be finite and >= 0"),
        (["--env", "fetch", "--action-cost", "1"], "--action-cost applies to --env point only"),
        # A setting the task never reads would be stored as if it mattered.
        (["--env", "fetch", "--c1", "3"], "--c1 changes nothing here: reward sparse does not"),
        (
            ["--env", "fetch", "--scenario", "s1", "--collision-penalty", "1"],
            "--collision-penalty changes nothing here: scenario s1 has no obstacle",
        ),
        (
            ["--env", "fetch", "--epochs", "2", "--curriculum", "1:obstacle-clearance=0.05"],
            "the stage after epoch 1: --obstacle-clearance changes nothing here: scenario s1",
        ),
        # No start of the obstacle's sweep is far enough from both grip and block.
        (
            ["--env", "fetch", "--scenario", "s2", "--obstacle-clearance", "0.2"],
            "--obstacle-clearance: obstacle_clearance=0.2 plus the obstacle radius 0.03",
        ),
        (
            ["--env", "fetch", "--scenario", "s2", "--epochs", "2"]
            + ["--curriculum", "1:obstacle-clearance=0.2"],
            "the stage after epoch 1: --obstacle-clearance: obstacle_clearance=0.2 plus",
        ),
    ],
)
def test_bad_arguments_fail_with_one_line_and_create_nothing(tmp_path, jax_cache, args, message):
    run_dir = tmp_path / "run"
    code, out, err = cli(*POINT, "--run-dir", run_dir, *args, cache=jax_cache)
    assert code == 2
    assert err.count("\n") == 1 and err.startswith("error: ") and message in err, err
    assert not run_dir.exists()


def test_memory_error_says_how_many_envs_and_how_large_a_buffer_fit(tmp_path, jax_cache):
    code, _, err = cli(
        *POINT, "--run-dir", tmp_path / "run", "--buffer-size", "1e13", cache=jax_cache
    )
    assert code == 2 and "--num-envs" in err and "transitions fits (--buffer-size)" in err


@pytest.mark.parametrize(
    "args, message",
    [
        ([], "already holds a run: pass --resume"),  # fresh run into a used directory
        (["--resume", None, "--num-envs", "4"], "num_envs 8 (stored) vs 4 (requested)"),
        (["--resume", None, "--episode-length", "8"], "episode_length 16 (stored) vs 8"),
        (["--resume", None, "--seed", "1"], "seed 0 (stored) vs 1"),
        (["--resume", None, "--env", "fetch"], "env 'point' (stored) vs 'fetch'"),
        (["--resume", None, "--run-dir", "elsewhere"], "name different runs"),
        # A value no run could have is that, not "another configuration".
        (["--resume", None, "--action-cost", "-1"], "error: --action-cost must be finite"),
    ],
)
def test_used_run_dir_and_mismatched_resume_fail_and_overwrite_nothing(
    runs, jax_cache, args, message
):
    run_dir = runs["split_dir"]
    before = snapshot(run_dir)
    args = [run_dir if a is None else a for a in args]
    if "--resume" in args:
        code, _, err = cli(*args, cache=jax_cache)
    else:
        code, _, err = cli(*POINT, "--run-dir", run_dir, *args, cache=jax_cache)
    assert code == 2
    assert err.count("\n") == 1 and err.startswith("error: ") and message in err, err
    assert snapshot(run_dir) == before


def test_resume_onto_an_env_of_other_sizes_fails_and_overwrites_nothing(runs, tmp_path, jax_cache):
    run_dir = tmp_path / "copy"
    shutil.copytree(runs["split_dir"], run_dir)
    config = json.loads((run_dir / "config.json").read_text())
    config["env_sizes"]["observation_size"] = 3  # as if the env's observation had changed
    (run_dir / "config.json").write_text(json.dumps(config))
    before = snapshot(run_dir)
    code, _, err = cli("--resume", run_dir, "--epochs", 5, cache=jax_cache)
    assert code == 2 and err.count("\n") == 1
    assert "was trained on an env of sizes" in err and "'observation_size': 3" in err
    assert snapshot(run_dir) == before


def test_a_run_dir_or_cache_that_cannot_be_created_fails_with_one_line(tmp_path):
    a_file = tmp_path / "file"
    a_file.write_text("")
    code, _, err = cli(*POINT, "--run-dir", a_file / "run", cache=tmp_path / "cache")
    assert code == 2 and err.count("\n") == 1, err
    assert f"--run-dir {a_file / 'run'}: cannot create it ({a_file} is not a directory)" in err
    code, _, err = cli(*POINT, "--run-dir", tmp_path / "run", cache=a_file / "cache")
    assert code == 2 and err.count("\n") == 1, err
    assert f"--jax-cache-dir {a_file / 'cache'}: cannot create it" in err
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize(
    "edit, message",
    [
        (lambda c: {}, "does not describe a run: KeyError: 'spec'"),
        (lambda c: [], "does not describe a run: TypeError"),
        (lambda c: c["spec"]["ddpg"].update(num_envs="abc") or c, "does not describe a run"),
        (
            lambda c: c["spec"]["env_config"].update(episode_length=-1) or c,
            "holds an invalid value: --episode-length must be a positive int",
        ),
        (lambda c: c["spec"].update(seed=None) or c, "does not describe a run: TypeError"),
    ],
)
def test_a_corrupt_config_json_fails_with_one_line(runs, tmp_path, jax_cache, edit, message):
    """train.py --resume and eval.py read a run's config.json the same way: a value
    that no new run could have is reported as the file's, in one line."""
    run_dir = tmp_path / "copy"
    shutil.copytree(runs["split_dir"], run_dir)
    config = json.loads((run_dir / "config.json").read_text())
    (run_dir / "config.json").write_text(json.dumps(edit(config)))
    before = snapshot(run_dir)
    code, _, err = cli("--resume", run_dir, cache=jax_cache)
    assert code == 2 and err.count("\n") == 1 and message in err, err
    assert f"{run_dir / 'config.json'}" in err and "another configuration" not in err
    assert snapshot(run_dir) == before


def test_resume_without_a_run_fails(tmp_path, jax_cache):
    code, _, err = cli("--resume", tmp_path, cache=jax_cache)
    assert code == 2 and "holds no run to resume" in err and err.count("\n") == 1
    code, _, err = cli("--resume", cache=jax_cache)
    assert code == 2 and err == "error: --resume needs a run directory: --resume RUN_DIR\n"


def test_nonfinite_loss_stops_with_a_message_and_keeps_the_last_good_checkpoint(
    tmp_path, jax_cache
):
    run_dir = tmp_path / "run"
    code, out, err = cli(
        *POINT, "--epochs", 3, "--run-dir", run_dir, "--debug-nan-epoch", 2, cache=jax_cache
    )
    assert code == 3
    last = err.strip().splitlines()[-1]
    assert last.startswith("error: non-finite loss in epoch 2: 10 of 10 updates"), err
    assert "last good checkpoint is epoch 1" in last
    assert checkpoint_epochs(run_dir) == [1]
    assert csv_epochs(run_dir) == [1]
    # The good state resumes: epoch 2 trains normally from the epoch-1 checkpoint.
    code, _, err = cli("--resume", run_dir, "--epochs", 2, cache=jax_cache)
    assert code == 0, err
    assert csv_epochs(run_dir) == [1, 2]


def test_nonfinite_parameters_with_finite_losses_are_not_saved(tmp_path, jax_cache):
    # The epoch's last update can leave NaN parameters that no loss of the epoch
    # saw: the state must not become "the last good checkpoint".
    run_dir = tmp_path / "run"
    code, _, err = cli(
        *POINT, "--epochs", 3, "--keep-checkpoints", 1, "--run-dir", run_dir,
        "--debug-nan-params-epoch", 2, cache=jax_cache,
    )  # fmt: skip
    assert code == 3
    last = err.strip().splitlines()[-1]
    assert last.startswith("error: non-finite network, optimiser or normaliser state after "
                           "epoch 2; this state was not saved"), err  # fmt: skip
    assert "last good checkpoint is epoch 1" in last
    assert checkpoint_epochs(run_dir) == [1]
    assert csv_epochs(run_dir) == [1]


def test_a_run_started_into_a_directory_claimed_meanwhile_writes_nothing_there(
    tmp_path, jax_cache, monkeypatch
):
    # Two train.py started together (one per GPU, say) plan the same directory,
    # since the default name is only as fine as the second. The other process
    # claims it while this one builds its env.
    monkeypatch.chdir(tmp_path)
    claimed = tmp_path / "runs" / "point-same-second"
    monkeypatch.setattr(run_lib, "default_run_dir", lambda spec: Path("runs/point-same-second"))
    make_env = run_lib.make_env

    def make_env_while_another_run_claims(spec):
        claimed.mkdir(parents=True, exist_ok=True)
        (claimed / "config.json").write_text("{}")
        return make_env(spec)

    monkeypatch.setattr(run_lib, "make_env", make_env_while_another_run_claims)
    code, out, err = cli(*POINT, "--epochs", 1, cache=jax_cache)
    assert code == 0, err
    assert "in runs/point-same-second-2 " in out
    assert (claimed / "config.json").read_text() == "{}"
    assert sorted(p.name for p in claimed.iterdir()) == ["config.json"]
    assert checkpoint_epochs(tmp_path / "runs" / "point-same-second-2") == [1]
    # A --run-dir given is not renamed: the run stops, leaving the other's files.
    claimed = tmp_path / "given"
    code, _, err = cli(*POINT, "--epochs", 1, "--run-dir", claimed, cache=jax_cache)
    assert code == 2 and "already holds a run, started since this one was planned" in err
    assert sorted(p.name for p in claimed.iterdir()) == ["config.json"]
    assert (claimed / "config.json").read_text() == "{}"


def test_a_resume_keeps_save_buffer_unless_told_otherwise(tmp_path, jax_cache):
    run_dir = tmp_path / "run"
    assert (
        cli(*POINT, "--epochs", 1, "--save-buffer", "--run-dir", run_dir, cache=jax_cache)[0] == 0
    )
    assert cli("--resume", run_dir, "--epochs", 2, cache=jax_cache)[0] == 0
    assert cli("--resume", run_dir, "--epochs", 3, "--no-save-buffer", cache=jax_cache)[0] == 0
    with Checkpointer(run_dir / "checkpoints") as checkpointer:
        held = [checkpointer.read_meta(e)["has_buffer"] for e in checkpointer.epochs()]
    assert held == [True, True, False]
    assert json.loads((run_dir / "config.json").read_text())["spec"]["save_buffer"] is False


class _Killed(BaseException):
    """A kill of the process, as far as the run can tell (nothing catches it)."""


def test_a_kill_right_after_a_checkpoint_loses_no_log_row(tmp_path, jax_cache, monkeypatch):
    run_dir = tmp_path / "run"

    def die():
        raise _Killed

    after_checkpoint(monkeypatch, 2, die)
    with pytest.raises(_Killed):
        cli(*POINT, "--epochs", 3, "--run-dir", run_dir, cache=jax_cache)
    monkeypatch.undo()
    assert checkpoint_epochs(run_dir) == [1, 2]
    assert csv_epochs(run_dir) == [1, 2]
    code, _, err = cli("--resume", run_dir, cache=jax_cache)
    assert code == 0, err
    assert csv_epochs(run_dir) == [1, 2, 3]


def test_a_signal_during_an_earlier_checkpoint_says_the_buffer_is_not_in_it(
    tmp_path, jax_cache, monkeypatch
):
    # --save-buffer-at-stop decides before the save; a signal that lands while
    # a non-final checkpoint is written stops the run after it, without the
    # buffer, and the run says so instead of letting the resume find out.
    run_dir = tmp_path / "run"
    after_checkpoint(monkeypatch, 2, lambda: os.kill(os.getpid(), signal.SIGINT))
    args = (*POINT, "--epochs", 4, "--run-dir", run_dir, "--save-buffer-at-stop")
    code, out, _ = cli(*args, cache=jax_cache)
    assert code == 128 + signal.SIGINT
    assert "stopped after epoch 2 (checkpoint saved without the replay buffer: the signal" in out
    with Checkpointer(run_dir / "checkpoints") as checkpointer:
        assert checkpointer.read_meta(2)["has_buffer"] is False


def test_sigint_ends_after_the_epoch_with_a_checkpoint_that_resume_picks_up(tmp_path, jax_cache):
    run_dir = tmp_path / "run"
    command = [
        sys.executable,
        str(TRAIN_PY),
        *POINT,
        "--epochs",
        "100000",
        "--allow-slow-cpu",  # the CPU guard would run its one-epoch check instead
        "--run-dir",
        str(run_dir),
    ]
    command += ["--jax-cache-dir", str(jax_cache)]
    process = subprocess.Popen(
        command,
        cwd=tmp_path,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )
    try:
        for line in process.stdout:
            if line.startswith("epoch "):
                break
        process.send_signal(signal.SIGINT)
        out, err = process.communicate(timeout=60)
    finally:
        process.kill()
    assert process.returncode == 128 + signal.SIGINT, err
    assert "SIGINT: stopping after the current epoch" in err
    assert "continue with: python train.py --resume" in out
    epochs = checkpoint_epochs(run_dir)
    rows = read_metrics_csv(run_dir / "metrics.csv")
    assert epochs and epochs[-1] == len(rows) == int(rows[-1]["epoch"])
    # The message names the checkpoint a second Ctrl-C would leave (epoch 1 was
    # printed, so saved, before the signal; the one in flight ends the run).
    named = int(err.split("a resume then starts from epoch ")[1].split(",")[0])
    assert 1 <= named <= epochs[-1] and epochs[-1] - named <= 1, err

    done = epochs[-1]
    code, out, err = cli("--resume", run_dir, "--epochs", done + 1, cache=jax_cache)
    assert code == 0, err
    assert f"restoring epoch {done}" in out and "holds no replay buffer" in out
    assert csv_epochs(run_dir)[-1] == done + 1


@pytest.mark.parametrize("epochs_printed", [0, 2])
def test_a_ctrl_c_outside_the_epoch_loop_says_which_checkpoint_is_left(
    monkeypatch, tmp_path, jax_cache, epochs_printed
):
    # Outside the loop (compiling, or closing after its last epoch) SIGINT is
    # Python's KeyboardInterrupt; the message must not claim that nothing was saved
    # once an epoch line (printed after its checkpoint) is out.
    def train_then_interrupted(setup, console):
        console.start(0, 2)
        for epoch in range(1, epochs_printed + 1):
            console.epoch(
                {"epoch": epoch, "env_steps": 0, "loss/actor": 0.0, "loss/critic": 0.0}
                | {"q/policy": 0.0, "env_steps_per_s": 1.0}
            )
        raise KeyboardInterrupt

    monkeypatch.setattr(run_lib, "train", train_then_interrupted)
    code, out, err = cli(*POINT, "--epochs", 2, "--run-dir", tmp_path / "run", cache=jax_cache)
    assert code == 130
    if epochs_printed:
        assert "interrupted after the training loop, whose last epoch (2) is checkpointed" in err
    else:
        assert "interrupted before the first epoch (no new checkpoint)" in err


def test_the_first_signal_names_the_checkpoint_a_second_one_would_leave(capsys):
    previous = signal.getsignal(signal.SIGINT)
    with run_lib.GracefulStop() as stop:
        signal.raise_signal(signal.SIGINT)
        assert stop.requested and signal.getsignal(signal.SIGINT) is signal.SIG_DFL
    assert "abort at once: no checkpoint is written yet" in capsys.readouterr().err
    assert signal.getsignal(signal.SIGINT) is previous
    with run_lib.GracefulStop(saved_epoch=3) as stop:
        stop.saved_epoch = 7  # the loop's save after epoch 7
        signal.raise_signal(signal.SIGTERM)
        assert stop.signum == signal.SIGTERM
    err = capsys.readouterr().err
    assert "SIGTERM: stopping" in err and "starts from epoch 7, the last checkpoint" in err


def test_every_ddpg_config_field_has_a_documented_flag():
    parser = train_cli.build_parser()
    text = parser.format_help()
    for name in spec_lib.DDPG_FIELDS:
        assert "--" + name.replace("_", "-") in text, name
    for flag in ("--scenario", "--reward", "--num-envs", "--epochs", "--preset", "--seed",
                 "--run-dir", "--resume", "--save-buffer", "--save-buffer-at-stop", "--eval-episodes", "--episode-length",
                 "--action-mode", "--dense-obstacle-term", "--c1", "--c2", "--c3", "--c-reach",
                 "--allow-slow-cpu", "--jax-cache-dir", "--batches-per-cycle",
                 "--cycles-per-epoch"):  # fmt: skip
        assert flag in text, flag
    options = vars(
        parser.parse_args(
            [
                "--hidden-sizes",
                "64",
                "64",
                "--gamma",
                "none",
                "--no-clip-target",
                "--buffer-size",
                "1e6",
                "--eval-episodes",
                "7",
                "--resume",
            ]  # fmt: skip
        )
    )
    assert options == {
        "hidden_sizes": [64, 64],
        "gamma": None,
        "clip_target": False,
        "buffer_size": 1_000_000,
        "n_test_rollouts": 7,
        "resume": True,
    }


def test_cpu_without_accelerator_runs_a_small_fetch_config_unless_allowed(tmp_path):
    options = {"scenario": "s2", "run_dir": str(tmp_path / "r")}
    setup = run_lib.plan_run(options, backend="cpu")
    assert "No GPU/TPU found" in setup.notice and "hours" in setup.notice
    assert "--allow-slow-cpu" in setup.notice
    # It offers the shipped trained run's evaluation, by a path that exists.
    offer = setup.notice.splitlines()[-1]
    assert "eval.py --run " in offer and "--episodes 1000 (~3 min)" in offer
    named = Path(offer.split("--run ")[1].split()[0])
    assert (named / "config.json").is_file() and named.resolve() == resources.TRAINED_EXAMPLE
    assert resources.trained_example_text(tmp_path) is None  # no run there: no offer
    spec = setup.spec
    assert spec.ddpg.num_envs == 2 and spec.episode_length == 10 and spec.epochs == 1
    assert spec.ddpg.n_cycles == 1 and spec.env_config["scenario"] == "s2"
    assert resources.estimate_cpu_seconds(spec) < 5 * 60

    slow = run_lib.plan_run({**options, "allow_slow_cpu": True}, backend="cpu")
    default_envs = default_config().num_envs
    assert slow.spec.ddpg.num_envs == default_envs and "Running a small" not in slow.notice
    gpu = run_lib.plan_run(options, backend="gpu")
    assert gpu.notice is None and gpu.spec.ddpg.num_envs == default_envs
    assert not (tmp_path / "r").exists()
    assert "curriculum" not in setup.notice
    staged = run_lib.plan_run(
        {**options, "curriculum": [(5, {"collision_penalty": 3.0})]}, backend="cpu"
    )
    assert staged.spec.curriculum == () and "begins no --curriculum stage (1 requested)" in (
        staged.notice
    )
    assert "It replaces" not in setup.notice  # no size flag given
    sized = {**options, "num_envs": 256, "epochs": 50, "batch_size": 32, "seed": 3}
    notice = run_lib.plan_run(sized, backend="cpu").notice
    assert "It replaces the --num-envs 256, --epochs 50 given." in notice  # batch 32 is kept


def test_cpu_prices_the_learner_updates_and_checks_the_point_env_too(tmp_path):
    """Few env steps do not make a run cheap: 2 epochs of the default learner are
    20,000 updates of batch 16,384 (~0.33 s each on 2 cores, RESULTS.md), hours."""
    few_steps = {"num_envs": 2, "epochs": 2, "n_test_rollouts": 2, "run_dir": str(tmp_path / "a")}
    setup = run_lib.plan_run(few_steps, backend="cpu")
    assert "20,000 updates of batch 16,384" in setup.notice and "Running a small" in setup.notice
    assert setup.spec.ddpg.n_batches == 4  # shrunk, not 2000 updates a cycle for hours
    assert 0.2 < resources.update_seconds(default_config()) < 0.5
    half = dataclasses.replace(default_config(), batch_size=8192)
    overhead = resources.CPU_UPDATE_OVERHEAD_SECONDS  # an update's cost past its samples
    assert resources.update_seconds(half) - overhead == pytest.approx(
        (resources.update_seconds(default_config()) - overhead) / 2
    )
    # The toy env gets the same check and the same small configuration.
    point = run_lib.plan_run({"env": "point", "run_dir": str(tmp_path / "p")}, backend="cpu")
    assert point.notice.startswith("No GPU/TPU found") and "PointReach steps" in point.notice
    assert "Running a small" in point.notice and point.spec.ddpg.num_envs == 2
    assert "eval.py --run" not in point.notice  # the Fetch policy's offer is for Fetch runs
    sized = {"env": "point", "num_envs": 16, "n_batches": 20, "batch_size": 256, "epochs": 3}
    small = run_lib.plan_run({**sized, "run_dir": str(tmp_path / "q")}, backend="cpu")
    assert "Running a small" not in small.notice and small.spec.ddpg.n_batches == 20  # ~8 s


def test_cpu_estimate_of_the_paper_preset_matches_the_run_trained_on_these_cores(tmp_path):
    """benchmarks/trained/paper-s1-sparse-250envs took 9374 s on the 2 cores by its
    own clock (RESULTS.md), on 0.008 s x 5; the estimate, fitted to one cycle's
    profile and not to this run, lands within 15% of it. The same command on 8
    substeps (paper-s1-sparse-250envs-xml-epoch6: the scene file's physics, the
    default's timestep without its contact cap) took 571 s an epoch at epochs
    3-6, which the substeps' scaling prices within 10% (unscaled: 480 s).
    S2 steps slower, fewer envs at once slower."""
    paper = {"preset": "paper", "num_envs": 250, "n_cycles": 10, "allow_slow_cpu": True}
    v32 = run_lib.plan_run({**paper, "timestep": 0.008, "run_dir": str(tmp_path / "v")}, backend="cpu")  # fmt: skip
    assert resources.estimate_cpu_seconds(v32.spec) == pytest.approx(9374, rel=0.15)
    s1 = run_lib.plan_run({**paper, "run_dir": str(tmp_path / "a")}, backend="cpu")
    epoch = resources.estimate_cpu_seconds(s1.spec, 6) - resources.estimate_cpu_seconds(s1.spec, 5)
    assert epoch == pytest.approx(571, rel=0.1)
    assert "env-steps/s at 250 envs" in s1.notice.splitlines()[0]
    s2 = run_lib.plan_run({**paper, "scenario": "s2", "run_dir": str(tmp_path / "b")}, backend="cpu")  # fmt: skip
    assert resources.env_steps_per_s(s2.spec, 250) < resources.env_steps_per_s(s1.spec, 250)
    assert resources.env_steps_per_s(s1.spec, 4) < resources.env_steps_per_s(s1.spec, 250) / 2


def test_cpu_resume_of_a_gpu_sized_run_is_refused_unless_allowed(tmp_path):
    """A resume cannot shrink to a small run, so on CPU it says what it costs and asks."""
    run_dir = tmp_path / "c1"
    shutil.copytree(ROOT / "benchmarks" / "trained" / "s2-sparse-penalty1-2048envs", run_dir)
    options = {"resume": str(run_dir), "epochs": 40, "collision_penalty": 3.0}
    with pytest.raises(run_lib.RunError) as refused:
        run_lib.plan_run(options, backend="cpu")
    message = str(refused.value)
    assert "\n" not in message and message.startswith("No GPU/TPU found")
    assert "the 15 epochs left of this run (2048 envs)" in message and "hours" in message
    assert "--allow-slow-cpu" in message

    allowed = run_lib.plan_run({**options, "allow_slow_cpu": True}, backend="cpu")
    assert allowed.notice.startswith("No GPU/TPU found") and allowed.spec.ddpg.num_envs == 2048
    assert allowed.changes["collision_penalty"] == (1.0, 3.0)
    assert run_lib.plan_run(options, backend="gpu").notice is None
    # Nothing left to train: no cost to state, and the resume says it is done.
    done = run_lib.plan_run({"resume": str(run_dir), "epochs": 25}, backend="cpu")
    assert done.notice is None


def test_critic_target_clip_follows_the_env_reward_range(tmp_path):
    def spec(**options):
        return run_lib.plan_run({**options, "run_dir": str(tmp_path / "r")}, backend="gpu").spec

    s2 = spec(scenario="s2", gamma=0.98, collision_penalty=0.0)  # eq. 1 alone
    assert (s2.ddpg.reward_min, s2.ddpg.reward_max) == (-2.0, 0.0)
    low, high = s2.ddpg.target_bounds(s2.episode_length)
    assert low == pytest.approx(-2.0 / 0.02) and high == 0.0
    s1 = spec(scenario="s1")
    assert s1.ddpg.target_bounds(100) == pytest.approx((-100.0, 0.0))  # γ = 1 - 1/T
    dense = spec(reward="dense")
    assert dense.ddpg.reward_min is None and dense.ddpg.reward_max == 0.0
    literal = spec(scenario="s2", reward="dense", dense_obstacle_term="literal")
    assert literal.ddpg.reward_min is None and literal.ddpg.reward_max is None
    assert spec(scenario="s2", reward_min=-5.0).ddpg.reward_min == -5.0  # explicit wins
    assert spec(scenario="s2", collision_penalty=2.0).ddpg.reward_min == -4.0


def test_the_default_preset_charges_obstacle_contact_in_s2_only(tmp_path):
    def spec(**options):
        return run_lib.plan_run({**options, "run_dir": str(tmp_path / "r")}, backend="gpu").spec

    s2 = spec(scenario="s2")
    assert s2.env_config["collision_penalty"] == 1.0 and s2.ddpg.reward_min == -3.0
    assert spec(scenario="s2", reward="dense").env_config["collision_penalty"] == 1.0
    assert spec(scenario="s2", preset="paper").env_config["collision_penalty"] == 0.0
    assert spec(scenario="s2", collision_penalty=0.0).env_config["collision_penalty"] == 0.0
    assert spec(scenario="s1").env_config["collision_penalty"] == 0.0  # nothing to touch
    # Both presets start the obstacle 3 cm clear of the gripper (EnvConfig's default).
    assert s2.env_config["obstacle_clearance"] == 0.03
    assert spec(scenario="s2", preset="paper").env_config["obstacle_clearance"] == 0.03
    assert "[default preset: 1, paper: 0]" in " ".join(
        train_cli.build_parser().format_help().split()
    )
    # The physics a run gets without flags, as --help states it: the scene
    # file's timestep (stored as None) with the 12-contact cap.
    assert (s2.env_config["timestep"], s2.env_config["max_contact_points"]) == (None, 12)
    help_text = " ".join(train_cli.build_parser().format_help().split())
    assert "'none': the XML's 0.005) [none;" in help_text
    assert "('none': all candidates) [12]" in help_text


def test_resume_of_a_run_stored_before_a_field_existed_reads_it_as_trained(tmp_path):
    """The committed S2 run's config.json predates collision_penalty: it was
    trained with 0, so a resume that asks for 1 changes it from 0 (not from
    today's default), and says so."""
    run = tmp_path / "s2"
    run.mkdir()
    shutil.copy(ROOT / "benchmarks" / "trained" / "s2-sparse-2048envs" / "config.json", run)
    stored = json.loads((run / "config.json").read_text())["spec"]["env_config"]
    assert "collision_penalty" not in stored and "obstacle_clearance" not in stored
    assert trained.read_run_spec(run)[1].env_config["obstacle_clearance"] == 0.0  # as trained
    setup = run_lib.plan_run({"resume": str(run), "collision_penalty": 1.0}, backend="gpu")
    assert setup.changes == {"collision_penalty": (0.0, 1.0), "reward_min": (-2.0, -3.0)}
    assert setup.spec.env_config["obstacle_clearance"] == 0.0  # not asked for: as trained


@pytest.mark.slow
def test_fetch_s2_dense_run_on_cpu_writes_logs_and_a_checkpoint(tmp_path, jax_cache):
    """The README's S2 / dense command trains end to end (a tiny configuration).

    One Fetch run through the CLI: compiling its epoch takes ~2 min on CI's
    CPU, so S2 dense, whose program holds everything S1's does (S1 parks the
    obstacle and drops its 9 features), stands for both.
    """
    run_dir = tmp_path / "s2-dense"
    code, out, err = cli(
        "--scenario", "s2", "--reward", "dense", "--num-envs", 2, "--episode-length", 5,
        "--epochs", 1, "--n-cycles", 1, "--n-batches", 2, "--batch-size", 8,
        "--eval-episodes", 2, "--buffer-size", 1000, "--run-dir", run_dir,
        cache=jax_cache,
    )  # fmt: skip
    assert code == 0, err
    assert "No GPU/TPU found" in out and "Running a small" not in out  # already small
    config = json.loads((run_dir / "config.json").read_text())
    env = config["spec"]["env_config"]
    assert config["spec"]["env"] == "fetch" and env["episode_length"] == 5
    assert (env["scenario"], env["reward"]) == ("s2", "dense")
    assert env["collision_penalty"] == 1.0  # the default preset's, and it says so
    assert "collision penalty 1 per contact step" in out
    sizes = config["env_sizes"]
    assert sizes["episode_length"] == 5 and sizes["action_size"] == 4
    assert sizes["observation_size"] == 25 + 9  # the S2 layout
    # eq. 2 is unbounded below: the critic target is clipped above only.
    ddpg = config["spec"]["ddpg"]
    assert ddpg["reward_min"] is None and ddpg["reward_max"] == 0.0
    (row,) = read_metrics_csv(run_dir / "metrics.csv")
    assert int(row["env_steps"]) == 2 * 5 and "test/is_success" in row
    assert float(row["rollout/return"]) < 0 and float(row["rollout/obstacle_distance"]) < 10.0
    assert "test/collided" in row and math.isfinite(float(row["loss/critic"]))
    assert "test/lift_success" in row and " | lift " in out  # Fetch's lift band, per epoch
    assert any(p.name.startswith("events.out.tfevents") for p in (run_dir / "tb").iterdir())
    assert checkpoint_epochs(run_dir) == [1]

    before = snapshot(run_dir)
    code, _, err = cli("--resume", run_dir, "--scenario", "s1", cache=jax_cache)
    assert code == 2 and err.count("\n") == 1 and "scenario 's2' (stored) vs 's1'" in err, err
    assert snapshot(run_dir) == before
    # A changeable field passes the check; the run is done, so nothing changes.
    code, out, err = cli("--resume", run_dir, "--collision-penalty", 3, cache=jax_cache)
    assert code == 0, err
    assert "has trained 1 epoch: nothing to do" in out and snapshot(run_dir) == before
    assert "resuming with changed settings" not in out


def stored_s2_run(tmp_path: Path, **options) -> Path:
    """A run directory whose config.json holds an S2 sparse spec (nothing trained)."""
    spec = spec_lib.build_spec({"scenario": "s2", "reward": "sparse", **options})
    run_dir = tmp_path / "stored"
    run_dir.mkdir(parents=True)
    (run_dir / "config.json").write_text(json.dumps({"spec": spec.to_dict()}))
    return run_dir


def plan_resume(run_dir: Path, **options) -> run_lib.Setup:
    """The plan of a resume of ``run_dir`` with ``options``, as on a GPU (nothing runs)."""
    return run_lib.plan_run({"resume": str(run_dir), **options}, backend="gpu")


def test_a_resume_may_change_the_collision_penalty_and_the_spawn_only(tmp_path):
    run_dir = stored_s2_run(tmp_path)

    plan = functools.partial(plan_resume, run_dir)

    assert plan().changes == {}
    raised = plan(collision_penalty=3.0)
    assert raised.spec.env_config["collision_penalty"] == 3.0
    # The critic's clip follows the env's reward range: -2 - C per step.
    assert raised.spec.ddpg.reward_min == -5.0
    assert raised.changes == {"collision_penalty": (1.0, 3.0), "reward_min": (-3.0, -5.0)}
    spawn = plan(obstacle_clearance=0.0)
    assert spawn.changes == {"obstacle_clearance": (0.03, 0.0)}
    assert spawn.spec.ddpg.reward_min == -3.0
    for options in ({"scenario": "s1"}, {"batch_size": 64}, {"collision_penalty": 3.0, "reward_min": -4.0}):  # fmt: skip
        with pytest.raises(run_lib.RunError, match="may change only --collision-penalty"):
            plan(**options)

    # The resume is recorded, and config.json's spec is the resumed run's from then on.
    stored = json.loads((run_dir / "config.json").read_text())
    run_lib._record_resume(raised, stored, from_epoch=5)
    written = json.loads((run_dir / "config.json").read_text())
    assert written["resumes"][-1]["changed"] == {
        "collision_penalty": [1.0, 3.0], "reward_min": [-3.0, -5.0]
    }  # fmt: skip
    assert spec_lib.RunSpec.from_dict(written["spec"]) == raised.spec
    assert plan().changes == {}  # a second resume without options keeps penalty 3


def test_a_resume_keeps_reward_bounds_that_were_given(tmp_path):
    run_dir = stored_s2_run(tmp_path, reward_min=-10.0)
    setup = plan_resume(run_dir, collision_penalty=3.0)
    assert setup.spec.ddpg.reward_min == -10.0
    assert setup.changes == {"collision_penalty": (1.0, 3.0)}


def test_a_given_bound_stays_even_where_it_equals_the_envs_and_the_other_follows(tmp_path):
    # -3 is the env's own bound at penalty 1, but it was given: it stays.
    equal = plan_resume(stored_s2_run(tmp_path / "a", reward_min=-3.0), collision_penalty=3.0)
    assert equal.spec.ddpg.reward_min == -3.0
    assert equal.changes == {"collision_penalty": (1.0, 3.0)}
    # A given reward_max leaves reward_min the env's: it follows the penalty.
    upper = plan_resume(stored_s2_run(tmp_path / "b", reward_max=1.0), collision_penalty=3.0)
    assert (upper.spec.ddpg.reward_min, upper.spec.ddpg.reward_max) == (-5.0, 1.0)
    assert upper.changes == {"collision_penalty": (1.0, 3.0), "reward_min": (-3.0, -5.0)}
    # A curriculum stage follows the same rule.
    staged = spec_lib.build_spec({
        "scenario": "s2", "epochs": 20, "reward_min": -3.0,
        "curriculum": [(5, {"collision_penalty": 3.0})],
    })  # fmt: skip
    assert spec_lib.spec_after(staged, 5)[0].ddpg.reward_min == -3.0
    # The env's bound may not move past a given one: one line, not a traceback.
    crossed = stored_s2_run(tmp_path / "x", collision_penalty=3.0, reward_max=-4.0)
    with pytest.raises(run_lib.RunError, match=r"moves reward_min to -3.0, past the given --reward-max -4.0"):  # fmt: skip
        plan_resume(crossed, collision_penalty=1.0)
    point = spec_lib.build_spec({
        "env": "point", "action_cost": 0.5, "reward_max": -1.5, "epochs": 4,
        "curriculum": [(2, {"action_cost": 0.0})],
    })  # fmt: skip
    with pytest.raises(run_lib.RunError, match="stage after epoch 2: the env's reward range moves"):
        spec_lib.spec_after(point, 2)
    assert spec_lib.RunSpec.from_dict(dataclasses.asdict(point)) == point  # tuples taken too

    # A run stored before the field: the options it was created with (config.json's
    # args, the given ones only) say which bounds were given; without them a bound
    # equal to the env's is the env's own.
    def stored_before(name, args=None, **options):
        run_dir = stored_s2_run(tmp_path / name, **options)
        config = json.loads((run_dir / "config.json").read_text())
        del config["spec"]["given_bounds"]
        if args is not None:
            config["args"] = args
        (run_dir / "config.json").write_text(json.dumps(config))
        return run_dir

    def resumed_min(run_dir):
        return plan_resume(run_dir, collision_penalty=3.0).spec.ddpg.reward_min

    given = {"scenario": "s2", "reward_min": -3.0}
    assert resumed_min(stored_before("c", args=given, reward_min=-3.0)) == -3.0
    # reward_min -4 at penalty 1, not given: left there by an earlier resume's
    # rule (nothing followed while a bound was given); it follows now.
    assert resumed_min(stored_before("c2", args={"scenario": "s2"}, reward_min=-4.0)) == -5.0
    assert resumed_min(stored_before("c3", reward_min=-3.0)) == -5.0  # no args
    assert resumed_min(stored_before("d", reward_min=-10.0)) == -10.0
    # Given on a resume of such a run (equal to the stored value), the bound is
    # recorded, so the next resume keeps it.
    run_dir = stored_before("e")
    pinned = plan_resume(run_dir, reward_min=-3.0)
    assert pinned.spec.given_bounds == ("reward_min",) and pinned.changes == {}
    run_lib._record_resume(pinned, json.loads((run_dir / "config.json").read_text()), 1)
    assert json.loads((run_dir / "config.json").read_text())["spec"]["given_bounds"] == ["reward_min"]  # fmt: skip
    assert plan_resume(run_dir, collision_penalty=3.0).spec.ddpg.reward_min == -3.0


def test_curriculum_stages_move_into_the_spec_with_the_reward_bounds(tmp_path):
    spec = spec_lib.build_spec({
        "scenario": "s2", "epochs": 20,
        "curriculum": [(10, {"collision_penalty": 5.0}),
                       (5, {"collision_penalty": 3.0, "obstacle_clearance": 0.0})],
    })  # fmt: skip
    assert [e for e, _ in spec.curriculum] == [5, 10]  # sorted
    assert spec_lib.RunSpec.from_dict(spec.to_dict()) == spec  # config.json round trip
    assert spec_lib.spec_after(spec, 4) == (spec, {})
    mid, changes = spec_lib.spec_after(spec, 7)
    assert mid.env_config["collision_penalty"] == 3.0 and mid.env_config["obstacle_clearance"] == 0
    assert mid.ddpg.reward_min == -5.0 and mid.stages_begun == 1
    assert mid.pending_stages == ((10, {"collision_penalty": 5.0}),)
    assert changes == {
        "collision_penalty": (1.0, 3.0), "obstacle_clearance": (0.03, 0.0), "reward_min": (-3.0, -5.0)
    }  # fmt: skip
    end, changes = spec_lib.spec_after(spec, 10)
    assert end == spec_lib.spec_after(mid, 10)[0] and end.pending_stages == ()
    assert end.curriculum == spec.curriculum  # the schedule stays: it is the run's identity
    assert end.ddpg.reward_min == -7.0 and changes["reward_min"] == (-3.0, -7.0)

    def plan(*stages, **options):
        options = {"scenario": "s2", "epochs": 20, "run_dir": str(tmp_path / "new"), **options}
        return run_lib.plan_run({**options, "curriculum": list(stages)}, backend="gpu")

    assert plan((5, {"collision_penalty": 3.0})).spec.curriculum[0][0] == 5
    with pytest.raises(run_lib.RunError, match="stage after epoch 5: --obstacle-clearance"):
        plan((5, {"obstacle_clearance": 0.5}))
    with pytest.raises(run_lib.RunError, match="may set --collision-penalty, --obstacle-clearance"):
        plan((5, {"batch_size": 64}))
    with pytest.raises(run_lib.RunError, match="two stages begin after the same epoch"):
        plan((5, {"collision_penalty": 3.0}), (5, {"obstacle_clearance": 0.0}))
    # Stored runs from before the fields read as without a curriculum.
    stored = spec.to_dict()
    del stored["curriculum"], stored["stages_begun"]
    assert spec_lib.RunSpec.from_dict(stored).curriculum == ()


def test_a_gated_stage_waits_for_its_epochs_test_success(tmp_path):
    """'25@0.8:...' begins after the first epoch from 25 on whose test success
    reaches 0.8; checking and building a stage ahead ignore the gate."""
    (stage,) = spec_lib.check_curriculum(
        [train_cli.parse_stage("5@0.8:collision-penalty=3")], "fetch", 20
    )
    assert stage == (5, {"collision_penalty": 3.0}, 0.8)
    assert spec_lib.stage_when(stage) == "after epoch 5 once test success >= 0.8"
    due = functools.partial(spec_lib.stage_due, stage)
    assert not due(4, 0.99) and not due(5, 0.79) and not due(6, None)
    assert due(5, 0.8) and due(9, 0.95) and due(4 + 1, 0.5, gated=False)
    ungated = (5, {"collision_penalty": 3.0})
    assert spec_lib.stage_due(ungated, 5, None) and not spec_lib.stage_due(ungated, 4, 1.0)
    # 9 of 10 test episodes, as the float32 mean and metrics.csv hold it, meet 0.9.
    nine_of_ten = float(np.float32(9) / np.float32(10))
    assert nine_of_ten < 0.9 and spec_lib.stage_due((5, {}, 0.9), 5, nine_of_ten)

    spec = spec_lib.build_spec({"scenario": "s2", "epochs": 20, "curriculum": [stage]})
    assert spec_lib.RunSpec.from_dict(spec.to_dict()) == spec  # config.json round trip
    assert spec.to_dict()["curriculum"] == [[5, {"collision_penalty": 3.0}, 0.8]]
    assert spec_lib.spec_after(spec, 9, gated=True, test_success=0.5) == (spec, {})
    began, changes = spec_lib.spec_after(spec, 9, gated=True, test_success=0.85)
    assert began.env_config["collision_penalty"] == 3.0 and began.pending_stages == ()
    assert spec_lib.spec_after(spec, 9)[0] == began  # ungated: by its epoch
    assert changes["collision_penalty"] == (1.0, 3.0)
    # What a resume without the epoch's row, and a run ending short of the gate, say.
    assert "metrics.csv has no test success for epoch 9" in run_lib._gate_unknown(spec, 9, None)
    assert (
        run_lib._gate_unknown(spec, 9, 0.5) is None and run_lib._gate_unknown(spec, 4, None) is None
    )
    assert "never began" in run_lib._gated_not_begun(spec, 20, 0.5)
    assert run_lib._gated_not_begun(spec, 20, 0.85) is None  # due after the last epoch

    # A resume reads the checkpointed epoch's test success from metrics.csv.
    (tmp_path / "metrics.csv").write_text("epoch,test/is_success\n1,0.25\n2,0.875\n")
    assert run_lib.test_success_at(tmp_path, 2) == 0.875
    assert run_lib.test_success_at(tmp_path, 3) is None
    assert run_lib.test_success_at(tmp_path / "none", 1) is None


def test_the_s2_recipe_in_help_is_a_valid_gated_stage():
    """--help names the measured S2 sparse recipe (RESULTS, NOTES v46); it
    parses, builds for the README's 21 epochs, and begins only at its gate."""
    help_text = " ".join(train_cli.build_parser().format_help().split())
    recipe = re.search(r"S2 sparse's recipe: --curriculum (\S+)\)", help_text.replace("- ", "-"))
    assert recipe, help_text
    stage = train_cli.parse_stage(recipe.group(1))
    assert stage == (8, {"collision_penalty": 3.0, "obstacle_clearance": 0.03}, 0.8)
    spec = spec_lib.build_spec({"scenario": "s2", "epochs": 21, "curriculum": [stage]})
    assert spec.env_config["collision_penalty"] == 1.0  # the default preset's, until the gate
    assert spec_lib.spec_after(spec, 9, gated=True, test_success=0.79) == (spec, {})
    began, changes = spec_lib.spec_after(spec, 9, gated=True, test_success=0.896)
    # The spawn clearance restates the default 3 cm: the stage raises the penalty only.
    assert changes["collision_penalty"] == (1.0, 3.0) and "obstacle_clearance" not in changes
    assert began.env_config["obstacle_clearance"] == spec.env_config["obstacle_clearance"] == 0.03


def test_a_ghost_obstacle_stage_makes_it_solid_with_s2s_reward_bounds(tmp_path):
    """'5@0.9:obstacle-ghost=false,collision-penalty=3': S1's task on S2's
    observation until the policy tests at 90%, then the solid obstacle."""
    stage = train_cli.parse_stage("5@0.9:obstacle-ghost=false,collision-penalty=3")
    assert stage == (5, {"obstacle_ghost": False, "collision_penalty": 3.0}, 0.9)
    assert train_cli.parse_stage("3:obstacle-ghost=TRUE")[1] == {"obstacle_ghost": True}
    options = {"scenario": "s2", "epochs": 20, "obstacle_ghost": True, "curriculum": [stage]}
    spec = spec_lib.build_spec(options)
    assert spec.ddpg.reward_min == -1.0  # a ghost costs nothing: S1's range
    assert spec_lib.RunSpec.from_dict(spec.to_dict()) == spec  # config.json round trip
    solid, changes = spec_lib.spec_after(spec, 6, gated=True, test_success=0.95)
    assert solid.env_config["obstacle_ghost"] is False and solid.ddpg.reward_min == -5.0
    assert changes == {
        "obstacle_ghost": (True, False), "collision_penalty": (1.0, 3.0), "reward_min": (-1.0, -5.0)
    }  # fmt: skip
    assert spec_lib.spec_after(spec, 6, gated=True, test_success=0.85) == (spec, {})

    def plan(**extra):
        new = {**options, "run_dir": str(tmp_path / "new"), **extra}
        return run_lib.plan_run(new, backend="gpu")

    assert plan().spec == spec
    with pytest.raises(run_lib.RunError, match="obstacle-ghost"):
        plan(curriculum=[(5, {"obstacle_ghost": 1.0})])  # a number, not a switch
    with pytest.raises(run_lib.RunError, match="already has --obstacle-ghost true then"):
        plan(curriculum=[(5, {"obstacle_ghost": True})])
    with pytest.raises(run_lib.RunError, match="obstacle-ghost"):
        plan(scenario="s1", curriculum=[])  # S1 has no obstacle to make a ghost
    # A resume may turn it solid too (the buffer's layout is S2's either way).
    run_dir = stored_s2_run(tmp_path, obstacle_ghost=True)
    resumed = plan_resume(run_dir, obstacle_ghost=False)
    assert resumed.changes["obstacle_ghost"] == (True, False)


def test_a_resume_keeps_the_schedule_and_says_what_it_overrides(tmp_path):
    run_dir = stored_s2_run(tmp_path, epochs=20, curriculum=[(5, {"collision_penalty": 3.0})])

    plan = functools.partial(plan_resume, run_dir)

    assert plan().notice is None and plan().spec.pending_stages[0][0] == 5  # no checkpoint yet
    assert (
        "stage after epoch 5 sets --collision-penalty again" in plan(collision_penalty=2.0).notice
    )
    assert "stage after epoch 5 is past --epochs 4" in plan(epochs=4).notice
    assert plan(curriculum=[(5, {"collision_penalty": 3.0})]).spec.curriculum[0][0] == 5
    with pytest.raises(run_lib.RunError, match="schedule is part of the run"):
        plan(curriculum=[(8, {"collision_penalty": 3.0})])


def test_spec_trained_at_undoes_the_changes_recorded_after_the_epoch():
    spec = run_lib.plan_run({"scenario": "s2", "collision_penalty": 5.0}, backend="gpu").spec
    stored = {
        "stages": [{"after_epoch": 10, "changed": {"collision_penalty": [1.0, 3.0]}}],
        "resumes": [
            {"from_epoch": 4, "epochs": 50},
            {"from_epoch": 10, "changed": {"collision_penalty": [1.0, 3.0]}},
            {"from_epoch": 20, "changed": {"collision_penalty": [3.0, 5.0],
                                           "reward_min": [-5.0, -7.0]}},
        ],
    }  # fmt: skip
    at = {e: trained.spec_trained_at(stored, spec, e) for e in (5, 10, 11, 20, 21)}
    assert {e: s.env_config["collision_penalty"] for e, s in at.items()} == {
        5: 1.0, 10: 1.0, 11: 3.0, 20: 3.0, 21: 5.0
    }  # fmt: skip
    assert at[20].ddpg.reward_min == -5.0 and at[21] is spec
    assert trained.spec_trained_at({}, spec, 1) is spec


def staged_run(run_dir: Path, epochs: int, stages: list, cache: Path, *extra):
    """train.py on PointReach with a curriculum, the buffer saved: (code, stdout, stderr)."""
    return cli(*POINT, "--epochs", epochs, "--save-buffer", *stages, "--run-dir", run_dir, *extra,
               cache=cache)  # fmt: skip


def test_curriculum_stages_begin_in_the_run_and_on_resume_alike(tmp_path, jax_cache):
    """A stage begins after its epoch in the running process (new env, new compile,
    same state) or, when the run stopped there, as the resume starts: both
    give the same run (buffer saved), and config.json ends with the stage's values."""
    stage = ["--curriculum", "1:action-cost=1"]
    straight, split = tmp_path / "straight", tmp_path / "split"
    code, out, err = staged_run(straight, 2, stage, jax_cache)
    assert code == 0, err
    assert "curriculum, from epoch 2: action_cost 0.0 -> 1.0, reward_min -1.0 -> -3.0" in out
    assert "compiled in the background in" in out
    config = json.loads((straight / "config.json").read_text())
    assert config["spec"]["env_config"]["action_cost"] == 1.0
    assert config["spec"]["ddpg"]["reward_min"] == -3.0 and config["spec"]["stages_begun"] == 1
    assert config["spec"]["curriculum"] == [[1, {"action_cost": 1.0}]]
    (begun,) = config["stages"]
    assert begun["after_epoch"] == 1 and begun["changed"]["action_cost"] == [0.0, 1.0]
    rows = read_metrics_csv(straight / "metrics.csv")
    # The rollouts pay the new action cost: returns fall by about T * E|a|^2.
    returns = [float(r["rollout/return"]) for r in rows]
    assert returns[1] < returns[0] - 1, returns
    assert float(rows[1]["compile_seconds"]) > 0  # the stage's compile, on its epoch's row
    # Each checkpoint is evaluated on the env it trained on.
    before, after = trained.load_policy(straight, epoch=1), trained.load_policy(straight)
    assert before.spec.env_config["action_cost"] == 0.0 and before.spec.ddpg.reward_min == -1.0
    assert after.epoch == 2 and after.spec.env_config["action_cost"] == 1.0

    code, out, err = staged_run(split, 2, stage, jax_cache, "--time-limit", 1e-3)
    assert code == 0 and "time limit reached after epoch 1 of 2" in out, err
    code, out, err = cli("--resume", split, cache=jax_cache)
    assert code == 0, err
    assert "resuming with changed settings: action_cost 0.0 -> 1.0, reward_min -1.0 -> -3.0" in out
    resumed = json.loads((split / "config.json").read_text())
    assert resumed["resumes"][-1]["changed"]["action_cost"] == [0.0, 1.0]
    assert resumed["spec"] == config["spec"]
    assert [s["after_epoch"] for s in resumed["stages"]] == [1]  # recorded as a stage too
    assert without_timing(read_metrics_csv(split / "metrics.csv")) == without_timing(rows)


def _scripted_test_success(monkeypatch, successes: dict[int, float]) -> None:
    """Each epoch's evaluation reports successes[epoch] as its test success (the
    epoch read back from the evaluation key), whatever the policy does."""
    epoch_of = {bytes(jax.device_get(run_lib.eval_key(0, e))): e for e in successes}
    original = run_lib.compile_functions

    def compile_scripted(env, config, ts, mesh=None):
        train_epoch, evaluate = original(env, config, ts, mesh)

        def evaluate_scripted(params, normalizer, key):
            test = dict(evaluate(params, normalizer, key))
            test["is_success"] = successes[epoch_of[bytes(jax.device_get(key))]]
            return test

        return train_epoch, evaluate_scripted

    monkeypatch.setattr(run_lib, "compile_functions", compile_scripted)


def test_a_gated_stage_begins_once_the_test_success_reaches_it_in_the_run_and_on_resume(
    tmp_path, jax_cache, monkeypatch
):
    """'1@0.5': epoch 1 tests at 0.25 and epoch 2 at 0.75, so the stage begins at
    epoch 3, in the run and in a resume of a run stopped after epoch 2; one whose
    test success never reaches its gate says so at the end."""
    _scripted_test_success(monkeypatch, {1: 0.25, 2: 0.75, 3: 0.5})
    stage = ["--curriculum", "1@0.5:action-cost=1"]
    straight, split = tmp_path / "straight", tmp_path / "split"
    code, out, err = staged_run(straight, 3, stage, jax_cache)
    assert code == 0, err
    assert "curriculum (each stage's programs compile while the epochs before it train): " \
        "after epoch 1 once test success >= 0.5: action_cost 1.0" in out  # fmt: skip
    assert "curriculum, from epoch 3: action_cost 0.0 -> 1.0" in out
    assert "curriculum, from epoch 2" not in out
    config = json.loads((straight / "config.json").read_text())
    assert [s["after_epoch"] for s in config["stages"]] == [2]
    assert config["spec"]["curriculum"] == [[1, {"action_cost": 1.0}, 0.5]]
    rows = read_metrics_csv(straight / "metrics.csv")
    assert [float(r["test/is_success"]) for r in rows] == [0.25, 0.75, 0.5]
    returns = [float(r["rollout/return"]) for r in rows]
    assert returns[2] < returns[1] - 1, returns  # epoch 3 pays the action cost

    # Stopped after epoch 1, then after epoch 2 (the stage is due then), then resumed.
    code, out, err = staged_run(split, 3, stage, jax_cache, "--time-limit", 1e-3)
    assert code == 0 and "time limit reached after epoch 1 of 3" in out, err
    code, out, err = cli("--resume", split, "--time-limit", 1e-3, cache=jax_cache)
    assert code == 0 and "time limit reached after epoch 2 of 3" in out, err
    assert "changed settings" not in out and "from epoch" not in out
    code, out, err = cli("--resume", split, cache=jax_cache)
    assert code == 0, err
    assert "resuming with changed settings: action_cost 0.0 -> 1.0" in out
    assert without_timing(read_metrics_csv(split / "metrics.csv")) == without_timing(rows)

    code, out, err = cli(*POINT, "--epochs", 3, "--curriculum", "1@0.9:action-cost=1",
                         "--run-dir", tmp_path / "never", cache=jax_cache)  # fmt: skip
    assert code == 0, err
    assert "note (curriculum): never began, the test success not reaching its gate: " \
        "the stage after epoch 1 once test success >= 0.9" in out  # fmt: skip
    assert "stages" not in json.loads((tmp_path / "never" / "config.json").read_text())


def test_a_stage_held_back_by_a_gated_one_begins_with_it_in_the_run_and_on_resume(
    tmp_path, jax_cache, monkeypatch
):
    """'1@0.5' then '2': the gate is met after epoch 3, so both stages begin at epoch 4,
    in one process and in a resume of a run stopped after epoch 3."""
    _scripted_test_success(monkeypatch, {1: 0.25, 2: 0.25, 3: 0.75, 4: 0.5})
    stages = ["--curriculum", "1@0.5:action-cost=1", "--curriculum", "2:action-cost=2"]
    straight, split = tmp_path / "straight", tmp_path / "split"
    code, out, err = staged_run(straight, 4, stages, jax_cache)
    assert code == 0, err
    assert "curriculum, from epoch 4: action_cost 0.0 -> 1.0" in out
    assert "curriculum, from epoch 4: action_cost 1.0 -> 2.0" in out
    config = json.loads((straight / "config.json").read_text())
    assert [s["after_epoch"] for s in config["stages"]] == [3, 3]
    assert config["spec"]["stages_begun"] == 2 and config["spec"]["env_config"]["action_cost"] == 2
    rows = read_metrics_csv(straight / "metrics.csv")

    code, out, err = staged_run(split, 4, stages, jax_cache, "--time-limit", 1e-3)
    assert code == 0, err
    for _ in range(2):
        code, out, err = cli("--resume", split, "--time-limit", 1e-3, cache=jax_cache)
        assert code == 0 and "changed settings" not in out, err
    code, out, err = cli("--resume", split, cache=jax_cache)
    assert code == 0 and "resuming with changed settings: action_cost 0.0 -> 2.0" in out, err
    assert without_timing(read_metrics_csv(split / "metrics.csv")) == without_timing(rows)


def test_a_stage_compiles_in_the_background_and_a_stop_waits_for_it(
    tmp_path, jax_cache, monkeypatch
):
    """The next stage's programs compile in a daemon thread from the start, for the
    state's shapes; a run that stops before the stage waits for that compile."""
    calls, original = [], run_lib.compile_functions

    def recorded(env, config, ts, mesh=None):
        background = threading.current_thread() is not threading.main_thread()
        calls.append((background, type(jax.tree.leaves(ts)[0]).__name__))
        if background:
            time.sleep(2.0)  # still compiling when the one-epoch piece stops
        return original(env, config, ts, mesh)

    monkeypatch.setattr(run_lib, "compile_functions", recorded)
    code, out, err = cli(*POINT, "--epochs", 2, "--curriculum", "1:action-cost=1",
                         "--time-limit", 1e-3, "--run-dir", tmp_path / "r",
                         cache=jax_cache)  # fmt: skip
    assert code == 0 and "time limit reached after epoch 1 of 2" in out, err
    assert calls == [(False, "ArrayImpl"), (True, "ShapeDtypeStruct")]
    assert "finishing the next curriculum stage's compile before exiting" in out
    assert run_lib.STAGE_COMPILE_THREAD not in [t.name for t in threading.enumerate()]


def test_a_stage_whose_background_compile_fails_compiles_in_the_foreground(
    tmp_path, jax_cache, monkeypatch
):
    original = run_lib.compile_functions

    def failing_in_background(env, config, ts, mesh=None):
        if threading.current_thread() is not threading.main_thread():
            raise RuntimeError("RESOURCE_EXHAUSTED while autotuning")
        return original(env, config, ts, mesh)

    monkeypatch.setattr(run_lib, "compile_functions", failing_in_background)
    code, out, err = cli(*POINT, "--epochs", 2, "--curriculum", "1:action-cost=1",
                         "--run-dir", tmp_path / "r", cache=jax_cache)  # fmt: skip
    assert code == 0, err
    assert "warning: the stage's background compile failed (RuntimeError: RESOURCE_EXHAUSTED" in out
    assert out.count("compiled in") == 2  # the first compile, then the stage's, here
    rows = read_metrics_csv(tmp_path / "r" / "metrics.csv")
    assert [int(r["epoch"]) for r in rows] == [1, 2] and float(rows[1]["compile_seconds"]) > 0


def checkpoint_buffers(run_dir: Path) -> dict[int, bool]:
    with Checkpointer(run_dir / "checkpoints") as ckpt:
        return {e: ckpt.read_meta(e)["has_buffer"] for e in ckpt.epochs()}


def test_time_limit_stops_after_an_epoch_and_resume_finishes(tmp_path, jax_cache):
    run_dir = tmp_path / "limited"
    code, out, err = cli(*POINT, "--epochs", 3, "--time-limit", 1e-3, "--run-dir", run_dir,
                         cache=jax_cache)  # fmt: skip
    assert code == 0, err
    assert "time limit reached after epoch 1 of 3" in out
    assert csv_epochs(run_dir) == [1]
    code, out, err = cli("--resume", run_dir, "--epochs", 3, cache=jax_cache)
    assert code == 0, err
    assert "resuming with an empty one" in out
    assert csv_epochs(run_dir) == [1, 2, 3]


def test_buffer_saved_at_stop_makes_time_limited_pieces_exact(runs, tmp_path, jax_cache):
    """--save-buffer-at-stop: only the piece's last checkpoint holds the buffer,
    and the pieces reproduce the straight --save-buffer run bit for bit."""
    run_dir = tmp_path / "pieces"
    code, out, err = cli(*POINT, "--epochs", 4, "--time-limit", 1e-3, "--save-buffer-at-stop",
                         "--run-dir", run_dir, cache=jax_cache)  # fmt: skip
    assert code == 0 and "time limit reached after epoch 1 of 4" in out, err
    assert checkpoint_buffers(run_dir) == {1: True}
    code, out, err = cli("--resume", run_dir, "--save-buffer-at-stop", cache=jax_cache)
    assert code == 0, err
    assert "empty" not in out
    assert checkpoint_buffers(run_dir) == {2: False, 3: False, 4: True}  # 4: the final epoch
    straight = read_metrics_csv(runs["straight_dir"] / "metrics.csv")
    assert without_timing(read_metrics_csv(run_dir / "metrics.csv")) == without_timing(straight)


def test_resume_of_a_run_copied_without_its_buffer_starts_an_empty_one(tmp_path, jax_cache):
    """A piece saved with --save-buffer-at-stop, copied without checkpoints/N/replay
    (the gigabytes), resumes with a warning that says so instead of failing to restore."""
    run_dir = tmp_path / "copied"
    code, out, err = cli(*POINT, "--epochs", 2, "--time-limit", 1e-3, "--save-buffer-at-stop",
                         "--run-dir", run_dir, cache=jax_cache)  # fmt: skip
    assert code == 0 and checkpoint_buffers(run_dir) == {1: True}, err
    shutil.rmtree(run_dir / "checkpoints" / "1" / "replay")
    code, out, err = cli("--resume", run_dir, cache=jax_cache)
    assert code == 0, err
    assert "saved with its replay buffer, but its 'replay' folder is missing" in out
    assert "resuming with an empty one" in out
    assert csv_epochs(run_dir) == [1, 2]


@pytest.mark.parametrize("value", ["0", "-5", "abc"])
def test_bad_time_limit_fails_cleanly(tmp_path, jax_cache, value):
    code, _, err = cli(*POINT, "--time-limit", value, "--run-dir", tmp_path / "r", cache=jax_cache)
    assert code == 2 and err.startswith("error:") and err.count("\n") == 1, err
    assert not (tmp_path / "r").exists()


def test_paper_preset_runs_the_papers_budget_at_the_requested_num_envs(tmp_path):
    def spec(**options):
        return run_lib.plan_run({**options, "run_dir": str(tmp_path / "r")}, backend="gpu").spec

    two = spec(preset="paper")
    assert (two.ddpg.num_envs, two.ddpg.n_batches, two.epochs) == (2, 40, 500)
    many = spec(preset="paper", num_envs=250, n_cycles=10)
    assert (many.ddpg.n_batches, many.epochs) == (5000, 20)  # 1e6 updates, 5e6 env steps
    assert many.ddpg.target_update_every == 40  # the paper's 25,000 polyak steps
    assert spec(preset="paper", target_update_every=None).ddpg.target_update_every is None
    assert spec(preset="paper", num_envs=250, n_cycles=10, epochs=3).epochs == 3
    assert spec(num_envs=250).epochs == 100  # the default preset is not scaled
