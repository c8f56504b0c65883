"""Data-parallel training (ddpg_jax.parallel) on PointReach.

In this process JAX has one CPU device: a mesh of one device must give the
single-device epoch. The two-device checks run in a subprocess started with
XLA_FLAGS=--xla_force_host_platform_device_count=2 (the flag only acts before
JAX initialises): this file run as a script prints their results as JSON.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import jax
import numpy as np
import pytest

from ddpg_jax import her, parallel
from ddpg_jax import run as run_lib
from ddpg_jax.config import DDPGConfig
from ddpg_jax.point_env import PointReach
from ddpg_jax.training import (
    init_seeds_train_state,
    init_sharded_train_state,
    init_train_state,
    make_seeds_train_epoch,
    make_train_epoch,
    make_update,
    seed_state,
)

CONFIG = DDPGConfig(
    hidden_sizes=(32, 32),
    batch_size=64,
    n_batches=4,
    n_cycles=2,
    num_envs=8,
    rollouts_per_cycle=2,
    buffer_size=8 * 40,  # 40 episodes, 20 per device on two
    target_update_every=2,
    max_grad_norm=1.0,  # clips the averaged (global) gradient
    n_test_rollouts=8,
)
EPISODE_LENGTH = 8


def _env():
    return PointReach(episode_length=EPISODE_LENGTH)


def _max_difference(a, b) -> float:
    diffs = [
        float(np.max(np.abs(np.asarray(x, np.float64) - np.asarray(y, np.float64)), initial=0.0))
        for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b), strict=True)
    ]
    return max(diffs)


@pytest.fixture(scope="module")
def plain_epoch():
    """The single-device epoch, compiled once for the tests that compare with it."""
    return make_train_epoch(_env(), CONFIG)


def test_one_device_mesh_equals_the_single_device_epoch(plain_epoch):
    env = _env()
    key = jax.random.PRNGKey(0)
    plain = init_train_state(key, env, CONFIG)
    mesh = parallel.make_mesh(jax.devices()[:1])
    sharded = init_sharded_train_state(key, env, CONFIG, mesh)
    sharded_epoch = make_train_epoch(env, CONFIG, mesh=mesh)
    for _ in range(2):
        plain, plain_metrics = plain_epoch(plain)
        sharded, sharded_metrics = sharded_epoch(sharded)
        # Same RNG streams and data; XLA may fuse (and so round) the two programs
        # differently: at the suite's -O0 (conftest) the second epoch's actions
        # differ by ~6e-8 and the state by ~2e-5. A wrong stream or batch is O(1).
        np.testing.assert_allclose(
            plain.replay.episodes.action, sharded.replay.episodes.action, rtol=0, atol=1e-6
        )
        assert _max_difference(plain, sharded) < 1e-4
        for name, value in plain_metrics.items():
            np.testing.assert_allclose(sharded_metrics[name], value, rtol=1e-5, atol=1e-6)
    assert int(sharded.replay.size) == int(plain.replay.size) == 40


def test_seeds_in_one_program_follow_their_single_seed_runs(plain_epoch):
    env = _env()
    keys = jax.random.split(jax.random.PRNGKey(3), 2)
    singles = [init_train_state(k, env, CONFIG) for k in keys]
    states, seeds_epoch = (
        init_seeds_train_state(keys, env, CONFIG),
        make_seeds_train_epoch(env, CONFIG),
    )
    assert states.replay.episodes.action.shape[0] == 2
    for _ in range(2):
        states, metrics = seeds_epoch(states)
        for s in range(2):
            singles[s], single_metrics = plain_epoch(singles[s])
            mine = seed_state(states, s)
            # Rounding apart (see the mesh test above); a wrong stream or a mixed seed is O(1).
            np.testing.assert_allclose(
                mine.replay.episodes.action, singles[s].replay.episodes.action, rtol=0, atol=1e-6
            )
            assert _max_difference(mine, singles[s]) < 1e-4
            for name, value in single_metrics.items():
                np.testing.assert_allclose(metrics[name][s], value, rtol=1e-5, atol=1e-6)
    # The seeds are independent learners: different data, different networks.
    assert (
        _max_difference(seed_state(states, 0).actor_params, seed_state(states, 1).actor_params)
        > 1e-2
    )
    assert _max_difference(seed_state(states, -1), seed_state(states, 1)) == 0.0
    with pytest.raises(IndexError, match="seed 2 out of range for 2 seeds"):
        seed_state(states, 2)  # JAX alone would clamp it to seed 1

    from benchmarks.epoch_profile import time_donating_epoch

    # The benchmarks' timer: each call takes the state the last one returned
    # (a donated one reused would raise), and nothing compiles again.
    compile_s, cycle_s = time_donating_epoch(seeds_epoch, states, CONFIG.n_cycles, repeats=2)
    assert 0.0 < cycle_s < float("inf") and compile_s == compile_s
    assert states.epochs.is_deleted() and seeds_epoch._cache_size() == 1


def test_sizes_must_divide_by_the_device_count():
    parallel.check_config(CONFIG, 8)
    with pytest.raises(ValueError, match=r"DDPGConfig\.num_envs 8 is not divisible by the 3"):
        parallel.check_config(CONFIG, 3)
    with pytest.raises(ValueError, match=r"DDPGConfig\.batch_size 40 is not divisible"):
        parallel.check_config(DDPGConfig(num_envs=16, batch_size=40), 16)
    assert parallel.shard_capacity(41, 4) == 40


# ---------------------------------------------------------------- two devices


def two_device_checks() -> dict:
    """Run in a process with two CPU devices; returns numbers for the test to check."""
    assert len(jax.devices()) == 2, jax.devices()
    env, key = _env(), jax.random.PRNGKey(1)
    mesh = parallel.make_mesh()
    out = {}

    # One update from the same batch: the whole batch on one device vs half per device.
    state, _ = make_train_epoch(env, CONFIG)(init_train_state(key, env, CONFIG))
    learner = state.replace(replay=None)
    single, sharded = make_update(env, CONFIG), make_update(env, CONFIG, mesh=mesh)
    replicated = jax.device_put(learner, parallel.state_shardings(mesh, state).replace(replay=None))
    ref, par, diffs, metric_diffs = learner, replicated, [], []
    for i in range(3):
        batch = her.sample_transitions(
            jax.random.PRNGKey(10 + i),
            state.replay.episodes,
            CONFIG.batch_size,
            strategy="future",
            future_p=CONFIG.future_p,
            compute_reward=env.compute_reward,
        )
        split = jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec(parallel.AXIS))
        ref, ref_metrics = single(ref, batch)
        par, par_metrics = sharded(par, jax.device_put(batch, split))
        diffs.append(_max_difference(ref, par))
        metric_diffs.append(_max_difference(ref_metrics, par_metrics))
        out.setdefault("loss/critic", float(ref_metrics["loss/critic"]))
    out["update_state_diff"] = diffs
    out["update_metric_diff"] = metric_diffs
    out["update_moved"] = _max_difference(learner.critic_params, ref.critic_params)
    # Device 0's part marked as drawn from a buffer with no valid episode: left
    # out of the mean, so the step is the one-device step on device 1's part.
    half = CONFIG.batch_size // 2
    masked = dict(batch, valid=batch["valid"].at[:half].set(0.0))
    one_part, _ = single(learner, jax.tree.map(lambda x: x[half:], batch))
    both, _ = sharded(replicated, jax.device_put(masked, split))
    out["masked_part_diff"] = _max_difference(one_part, both)
    out["masked_part_moved"] = _max_difference(learner.critic_params, both.critic_params)

    # Two short epochs over both devices.
    ts = init_sharded_train_state(key, env, CONFIG, mesh)
    train_epoch = make_train_epoch(env, CONFIG, mesh=mesh)
    metrics = []
    for _ in range(2):
        ts, m = train_epoch(ts)
        metrics.append({k: float(v) for k, v in jax.device_get(m).items()})
    out["epoch_metrics"] = metrics
    replicated_state = ts.replace(replay=ts.replay.replace(episodes=None))
    out["replica_mismatches"] = [
        jax.tree_util.keystr(path)
        for path, leaf in jax.tree_util.tree_leaves_with_path(replicated_state)
        if not all(
            np.array_equal(np.asarray(leaf.addressable_shards[0].data), np.asarray(s.data))
            for s in leaf.addressable_shards[1:]
        )
    ]
    shards = [np.asarray(s.data) for s in ts.replay.episodes.action.addressable_shards]
    out["buffer_shard_shapes"] = [list(s.shape) for s in shards]
    out["buffer_shards_differ"] = not np.array_equal(shards[0], shards[1])
    out["per_shard_size"] = int(ts.replay.size)
    out["episodes"] = int(ts.episodes)
    out["updates"] = int(ts.updates)
    try:
        make_train_epoch(env, DDPGConfig(num_envs=3, batch_size=64, buffer_size=1000), mesh=mesh)
        out["odd_envs_error"] = None
    except ValueError as e:
        out["odd_envs_error"] = str(e)
    out.update(_two_device_cli_run())
    return out


def _two_device_cli_run() -> dict:
    """train() over both devices (the default): 2 epochs straight vs 1 + a resume."""
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        cache = str(Path(tmp) / "jax_cache")  # the resume reuses the first run's compiles
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
        options = dict(
            env="point",
            episode_length=EPISODE_LENGTH,
            seed=3,
            save_buffer=True,
            jax_cache_dir=cache,
            **{k: getattr(CONFIG, k) for k in ("hidden_sizes", "batch_size", "n_batches")},
            **{k: getattr(CONFIG, k) for k in ("n_cycles", "num_envs", "rollouts_per_cycle")},
            **{k: getattr(CONFIG, k) for k in ("buffer_size", "target_update_every")},
            **{k: getattr(CONFIG, k) for k in ("max_grad_norm", "n_test_rollouts")},
        )
        setup = run_lib.plan_run({**options, "epochs": 2, "run_dir": f"{tmp}/straight"})
        out["cli_devices"] = setup.devices
        straight = run_lib.train(setup).records
        run_lib.train(run_lib.plan_run({**options, "epochs": 1, "run_dir": f"{tmp}/split"}))
        resumed = run_lib.train(
            run_lib.plan_run({"resume": f"{tmp}/split", "epochs": 2, "jax_cache_dir": cache})
        ).records
        keys = ("loss/critic", "loss/actor", "q/policy", "test/return", "buffer/episodes")
        out["cli_straight"] = [{k: r[k] for k in keys} for r in straight]
        out["cli_resumed"] = [{k: r[k] for k in keys} for r in resumed]
        config = json.loads(Path(f"{tmp}/split/config.json").read_text())
        out["cli_train_devices"] = [config["train_devices"], config["resumes"][-1]["train_devices"]]
    return out


@pytest.fixture(scope="module")
def two_devices():
    flags = f"{os.environ.get('XLA_FLAGS', '')} --xla_force_host_platform_device_count=2"
    env = dict(os.environ, XLA_FLAGS=flags.strip())  # and the suite's flags (conftest)
    env.update(JAX_PLATFORMS="cpu", MUJOCO_GL="disable")
    start = time.perf_counter()
    # The timeout only catches a hang: alone this takes ~65 s, beside the other worker 2x that.
    proc = subprocess.run(
        [sys.executable, __file__], capture_output=True, text=True, env=env, timeout=600
    )
    assert proc.returncode == 0, proc.stderr[-4000:]
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    result["seconds"] = time.perf_counter() - start
    return result


def test_two_device_update_equals_the_one_device_update(two_devices):
    assert two_devices["update_moved"] > 1e-4  # the updates did change the parameters
    assert max(two_devices["update_state_diff"]) < 1e-6, two_devices["update_state_diff"]
    assert max(two_devices["update_metric_diff"]) < 1e-5, two_devices["update_metric_diff"]
    assert two_devices["masked_part_moved"] > 1e-4
    assert two_devices["masked_part_diff"] < 1e-6, two_devices["masked_part_diff"]


def test_two_device_epochs_run_with_replicated_parameters(two_devices):
    for metrics in two_devices["epoch_metrics"]:
        assert all(np.isfinite(v) for v in metrics.values()), metrics
        assert metrics["health/nonfinite_updates"] == 0
    last = two_devices["epoch_metrics"][-1]
    inserted = 2 * CONFIG.n_cycles * CONFIG.episodes_per_cycle  # 64 into 40 slots
    assert two_devices["episodes"] == inserted
    assert last["counters/env_steps"] == inserted * EPISODE_LENGTH
    assert two_devices["updates"] == 2 * CONFIG.n_cycles * CONFIG.n_batches
    assert two_devices["buffer_shard_shapes"] == [[20, EPISODE_LENGTH, 2]] * 2
    assert two_devices["per_shard_size"] == 20 and last["buffer/episodes"] == 40
    assert two_devices["buffer_shards_differ"]  # each device its own envs and RNG stream
    assert two_devices["replica_mismatches"] == []
    assert "num_envs 3 is not divisible by the 2 devices" in two_devices["odd_envs_error"]
    print(f"two-device checks: {two_devices['seconds']:.1f} s")


def test_train_spreads_over_all_devices_and_resumes_exactly(two_devices):
    assert two_devices["cli_devices"] == 2 and two_devices["cli_train_devices"] == [2, 2]
    assert two_devices["cli_resumed"] == two_devices["cli_straight"][1:]  # the buffer shards too
    assert two_devices["cli_straight"][-1]["buffer/episodes"] == 40


if __name__ == "__main__":
    print(json.dumps(two_device_checks()))
