"""End to end on PointReach: HER learns fast, no-HER does not, one trace per session.

Each jitted function is compiled once per module (module-scoped fixtures).
"""

import dataclasses
import time

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from ddpg_jax import her
from ddpg_jax.config import DDPGConfig
from ddpg_jax.point_env import TOY_CONFIG, PointReach
from ddpg_jax.rollout import make_rollout
from ddpg_jax.training import (
    env_steps,
    init_train_state,
    make_evaluate,
    make_train_epoch,
    make_update,
    networks_for,
)

pytestmark = pytest.mark.slow

EPOCHS = 30
LEARN = TOY_CONFIG


class CountingPointReach(PointReach):
    """Counts Python executions of reset, i.e. traces of the functions that call it."""

    traces = 0

    def reset(self, key):
        self.traces += 1
        return super().reset(key)


def run(strategy: str, seed: int = 0, **overrides) -> dict:
    start = time.perf_counter()
    env = CountingPointReach()
    config = dataclasses.replace(LEARN, replay_strategy=strategy, **overrides)
    state = init_train_state(jax.random.PRNGKey(seed), env, config)
    train_epoch = make_train_epoch(env, config)
    traces = [env.traces]
    metrics = []
    for _ in range(EPOCHS):
        state, m = train_epoch(state)
        metrics.append(jax.device_get(m))
        traces.append(env.traces)
    evaluate = make_evaluate(env, config)
    result = jax.device_get(evaluate(state.actor_params, state.normalizer, jax.random.PRNGKey(99)))
    return dict(
        env=env,
        config=config,
        state=state,
        metrics=metrics,
        eval=result,
        traces=traces,
        cache_size=train_epoch._cache_size(),
        seconds=time.perf_counter() - start,
    )


@pytest.fixture(scope="module")
def her_run():
    return run("future")


@pytest.fixture(scope="module")
def no_her_run():
    return run("none")


@pytest.fixture(scope="module")
def bf16_run():
    return run("future", compute_dtype="bfloat16")


def test_her_reaches_90_percent_within_60_seconds(her_run):
    assert her_run["eval"]["is_success"] >= 0.9, her_run["eval"]
    assert her_run["seconds"] <= 60.0
    assert her_run["eval"]["episodes"] == 1000


def test_without_her_it_does_clearly_worse_in_the_same_budget(her_run, no_her_run):
    success = no_her_run["eval"]["is_success"]
    assert success <= 0.3 and success <= her_run["eval"]["is_success"] - 0.5


def test_bfloat16_networks_learn_as_float32_ones(her_run, bf16_run):
    """Mixed precision (bfloat16 matmuls, float32 parameters and losses) does not
    hurt learning here: same budget, same seed, success within 5 points."""
    assert bf16_run["config"].compute_dtype == "bfloat16"
    success = bf16_run["eval"]["is_success"]
    assert success >= 0.9 and abs(success - her_run["eval"]["is_success"]) <= 0.05, success


def test_train_epoch_traces_once(her_run):
    traces = her_run["traces"]
    assert traces[1] > traces[0]  # the first call traced
    assert traces[-1] == traces[1]  # later epochs reused it
    assert her_run["cache_size"] == 1


def test_epoch_metrics_and_counters(her_run):
    config, state, env = her_run["config"], her_run["state"], her_run["env"]
    last = her_run["metrics"][-1]
    for key in (
        "rollout/is_success",
        "rollout/return",
        "loss/critic",
        "loss/actor",
        "q/data",
        "q/policy",
        "q/target",
        "health/nonfinite_updates",
        "health/dropped_episodes",
        "buffer/episodes",
        "counters/env_steps",
        "counters/updates",
    ):
        assert np.isfinite(last[key]), key
    episodes = EPOCHS * config.n_cycles * config.num_envs
    assert int(state.episodes) == episodes and int(state.epochs) == EPOCHS
    assert env_steps(state, env.episode_length) == episodes * env.episode_length
    assert last["counters/env_steps"] == episodes * env.episode_length
    assert int(state.updates) == EPOCHS * config.n_cycles * config.n_batches
    assert int(state.replay.size) == episodes == last["buffer/episodes"]
    assert last["health/nonfinite_updates"] == 0 and last["health/dropped_episodes"] == 0
    # Sparse rewards in {-1, 0} and clipped targets keep Q in [-1/(1-γ), 0].
    assert -1 / (1 - config.discount(env.episode_length)) <= last["q/policy"] <= 0
    assert last["rollout/is_success"] > her_run["metrics"][0]["rollout/is_success"]


SMALL = DDPGConfig(
    hidden_sizes=(16,),
    batch_size=32,
    n_batches=3,
    n_cycles=2,
    num_envs=8,
    rollouts_per_cycle=2,
    buffer_size=8 * 40,  # 40 episodes: wraps in the second epoch, not a multiple of 16
    target_update_every=2,
    noise_type="ou",
    n_test_rollouts=16,
)


class BandedPointReach(PointReach):
    """PointReach with Fetch's target-band hook: a goal with x > 0 is a lift target."""

    LIFT_BAND = 2

    def target_band(self, goal):
        return jnp.where(goal[..., 0] > 0, self.LIFT_BAND, 0).astype(jnp.int32)


def test_evaluate_reports_the_success_rate_over_the_lift_targets(her_run):
    """lift_success is the success rate of the episodes whose target is in the
    lift band, the same episodes the rollout gives for the same keys."""
    # Episodes too short to reach every goal: some succeed, some fail.
    env, config, state = BandedPointReach(episode_length=3), her_run["config"], her_run["state"]
    key = jax.random.PRNGKey(5)
    evaluate = make_evaluate(env, config, num_episodes=64, num_envs=32)
    got = jax.device_get(evaluate(state.actor_params, state.normalizer, key))
    rollout = make_rollout(env, networks_for(env, config), explore=None)
    success, lift = [], []
    for chunk_key in jax.random.split(key, 2):
        result = rollout(state.actor_params, state.normalizer, chunk_key, 32)
        success.append(np.asarray(result.final_metrics["is_success"]))
        lift.append(np.asarray(result.episodes.desired_goal[:, 0, 0]) > 0)
    success, lift = np.concatenate(success), np.concatenate(lift)
    assert 0 < lift.sum() < lift.size
    assert got["is_success"] == pytest.approx(success.mean())
    assert got["lift_success"] == pytest.approx(success[lift].mean())
    assert success[lift].mean() != pytest.approx(success.mean())  # the band is told apart
    assert "lift_success" not in her_run["eval"]  # an env without bands has none


@pytest.fixture(scope="module")
def unstable_setup():
    env = PointReach(episode_length=8, unstable_prob=0.4)
    state = init_train_state(jax.random.PRNGKey(3), env, SMALL)
    return env, make_train_epoch(env, SMALL), state


def test_unstable_episodes_are_dropped_counted_and_never_poison(unstable_setup):
    env, train_epoch, state = unstable_setup
    state, metrics = train_epoch(state)
    valid = np.asarray(state.replay.episodes.valid)
    inserted = SMALL.n_cycles * SMALL.episodes_per_cycle
    dropped = metrics["health/dropped_episodes"]
    assert 0 < dropped < inserted and dropped == inserted - valid.sum()
    assert 0 < metrics["rollout/physics_unstable"] < 1
    for leaf in jax.tree.leaves((state.replay, state.normalizer, state.critic_params)):
        assert np.all(np.isfinite(np.asarray(leaf, np.float64)))
    assert np.isfinite(metrics["loss/critic"]) and metrics["health/nonfinite_updates"] == 0
    # The targets moved (polyak every 2 updates) but still differ from the online nets.
    first_kernel = jax.tree.leaves(state.target_critic_params)[0]
    assert not np.allclose(first_kernel, jax.tree.leaves(state.critic_params)[0])

    # Second epoch: the ring wraps (64 episodes into 40 slots).
    state, _ = train_epoch(state)
    assert int(state.replay.size) == 40 and int(state.replay.insert_pos) == 64 % 40

    evaluate = make_evaluate(env, SMALL, num_episodes=32, num_envs=16)
    result = evaluate(state.actor_params, state.normalizer, jax.random.PRNGKey(0))
    assert result["episodes"] == 32 and 0 <= result["physics_unstable"] <= 1


def test_an_empty_buffer_is_never_fitted(unstable_setup):
    """Draws from a buffer with no valid episode fall on episode 0's slot
    (valid 0): the update leaves the networks as they were. The same slots
    marked valid move them, so the check can fail. The slots hold noise, as an
    all-zero slot gives zero gradients at initialisation whatever the mask."""
    env = unstable_setup[0]
    state = init_train_state(jax.random.PRNGKey(6), env, SMALL)  # the fixture's is donated
    rng = np.random.default_rng(0)
    episodes = jax.tree.map(
        lambda x: jnp.asarray(rng.normal(size=x.shape), x.dtype), state.replay.episodes
    )
    update, learner = make_update(env, SMALL), state.replace(replay=None)

    def moved(valid):
        batch = her.sample_transitions(
            jax.random.PRNGKey(0),
            episodes.replace(valid=valid),
            SMALL.batch_size,
            strategy="future",
            future_p=SMALL.future_p,
            compute_reward=env.compute_reward,
        )
        assert np.all(np.asarray(batch["valid"]) == np.max(np.asarray(valid)))
        after, metrics = update(learner, batch)
        assert np.isfinite(metrics["loss/critic"])
        diff = jax.tree.map(
            lambda a, b: jnp.max(jnp.abs(a - b)), learner.critic_params, after.critic_params
        )
        return max(float(d) for d in jax.tree.leaves(diff))

    assert moved(jnp.zeros_like(episodes.valid)) == 0.0
    assert moved(jnp.ones_like(episodes.valid)) > 0.0


def test_nonfinite_losses_are_exposed(unstable_setup):
    _, train_epoch, _ = unstable_setup
    env = unstable_setup[0]
    state = init_train_state(jax.random.PRNGKey(4), env, SMALL)
    state = state.replace(
        critic_params=jax.tree.map(lambda x: jnp.full_like(x, jnp.nan), state.critic_params)
    )
    _, metrics = train_epoch(state)
    assert np.isnan(metrics["loss/critic"])
    assert metrics["health/nonfinite_updates"] == SMALL.n_cycles * SMALL.n_batches


def test_a_polyak_step_every_n_batches_updates_is_one_step_per_cycle():
    """The paper preset's polyak step every 40 updates is, at its 40 updates per
    cycle, baselines' one step per cycle (target_update_every None)."""
    env = PointReach(episode_length=8)
    per_cycle = dataclasses.replace(SMALL, target_update_every=None)
    every = dataclasses.replace(SMALL, target_update_every=SMALL.n_batches)
    often = dataclasses.replace(SMALL, target_update_every=1)
    states = {}
    for name, config in [("per_cycle", per_cycle), ("every", every), ("often", often)]:
        state = init_train_state(jax.random.PRNGKey(5), env, config)
        states[name], _ = make_train_epoch(env, config)(state)
    targets = {name: jax.tree.leaves(s.target_critic_params) for name, s in states.items()}
    # Equal up to float rounding (the two programs fuse the step differently) ...
    for a, b in zip(targets["per_cycle"], targets["every"], strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-6, atol=1e-8)
    # ... where a step after every update moves the targets by far more.
    pairs = zip(targets["per_cycle"], targets["often"], strict=True)
    gap = max(np.max(np.abs(a - b)) for a, b in pairs)
    assert gap > 1e-4, gap
