"""HER episode buffer (ring insertion, sizes) and sampler (relabelling, rewards)."""

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from ddpg_jax import her, replay
from ddpg_jax.point_env import PointReach

T = 6
OBS, GOAL, ACT = 3, 2, 2
ENV = PointReach(dim=2, episode_length=T, distance_threshold=0.3, action_cost=0.5)
BATCH = 20_000


def make_episodes(num, seed=0, valid=None) -> replay.Episodes:
    """Random episodes whose floats are all distinct, so a goal identifies its (e, t')."""
    rng = np.random.default_rng(seed)
    action = rng.uniform(-1, 1, (num, T, ACT)).astype(np.float32)
    return replay.Episodes(
        observation=jnp.asarray(rng.normal(size=(num, T + 1, OBS)), jnp.float32),
        # A small box: relabelled goals at t' = t+1 succeed, others often miss.
        achieved_goal=jnp.asarray(rng.uniform(-0.4, 0.4, (num, T + 1, GOAL)), jnp.float32),
        desired_goal=jnp.asarray(rng.uniform(-0.4, 0.4, (num, T, GOAL)), jnp.float32),
        action=jnp.asarray(action),
        reward_info={"action_sq": jnp.asarray(np.sum(action**2, axis=-1))},
        valid=jnp.ones((num,), jnp.float32) if valid is None else jnp.asarray(valid, jnp.float32),
    )


def spec() -> replay.EpisodeSpec:
    return replay.EpisodeSpec(
        observation_size=OBS,
        goal_size=GOAL,
        action_size=ACT,
        episode_length=T,
        reward_info={"action_sq": jax.ShapeDtypeStruct((), jnp.float32)},
    )


@functools.cache
def sampler(strategy: str, future_p: float):
    return jax.jit(
        functools.partial(
            her.sample_transitions,
            batch_size=BATCH,
            strategy=strategy,
            future_p=future_p,
            compute_reward=ENV.compute_reward,
        )
    )


@pytest.fixture(scope="module")
def buffer():
    """Capacity 10, 7 episodes inserted, the one at slot 3 marked invalid."""
    valid = np.ones(7)
    valid[3] = 0
    state = replay.init_replay(spec(), 10)
    return replay.insert(state, make_episodes(7, valid=valid))


def as_numpy(tree):
    return jax.tree.map(np.asarray, tree)


def expected_reward(next_ag, goal, action_sq):
    miss = np.linalg.norm(next_ag - goal, axis=-1) > ENV.distance_threshold
    return -miss.astype(np.float32) - 0.5 * action_sq


def check_common(batch, eps):
    """Fields that do not depend on the strategy, and the recomputed reward."""
    e, t = batch["episode"], batch["t"]
    assert set(np.unique(e)) == {0, 1, 2, 4, 5, 6}  # filled, valid slots only
    assert set(np.unique(t)) == set(range(T))
    np.testing.assert_array_equal(batch["observation"], eps.observation[e, t])
    np.testing.assert_array_equal(batch["next_observation"], eps.observation[e, t + 1])
    np.testing.assert_array_equal(batch["achieved_goal"], eps.achieved_goal[e, t])
    np.testing.assert_array_equal(batch["next_achieved_goal"], eps.achieved_goal[e, t + 1])
    np.testing.assert_array_equal(batch["action"], eps.action[e, t])
    np.testing.assert_array_equal(batch["valid"], 1.0)
    reward = expected_reward(
        eps.achieved_goal[e, t + 1], batch["goal"], eps.reward_info["action_sq"][e, t]
    )
    np.testing.assert_allclose(batch["reward"], reward, rtol=1e-6, atol=1e-6)
    not_relabelled = ~batch["relabelled"]
    np.testing.assert_array_equal(
        batch["goal"][not_relabelled], eps.desired_goal[e, t][not_relabelled]
    )


def share_tolerance(p):
    return 5 * np.sqrt(p * (1 - p) / BATCH)


def test_future_goals_are_achieved_goals_of_the_same_episode_later(buffer):
    eps = as_numpy(buffer.episodes)
    batch = as_numpy(sampler("future", 0.8)(jax.random.PRNGKey(1), buffer.episodes))
    check_common(batch, eps)
    e, t, relabelled = batch["episode"], batch["t"], batch["relabelled"]
    assert abs(relabelled.mean() - 0.8) < share_tolerance(0.8)

    # Independently of goal_t: the goal equals ag[e, t'] for exactly one t', and t < t' ≤ T.
    matches = np.all(eps.achieved_goal[e] == batch["goal"][:, None, :], axis=-1)  # (B, T+1)
    assert np.all(matches[relabelled].sum(axis=1) == 1)
    t_prime = np.argmax(matches, axis=1)[relabelled]
    np.testing.assert_array_equal(t_prime, batch["goal_t"][relabelled])
    assert np.all(t_prime > t[relabelled]) and np.all(t_prime <= T)
    np.testing.assert_array_equal(batch["goal_t"][~relabelled], -1)

    # t' is uniform over {t+1, .., T}: both ends occur, the centred offset averages 1/2.
    assert np.any(t_prime == t[relabelled] + 1) and np.any(t_prime == T)
    span = T - t[relabelled]
    offset = (t_prime - t[relabelled] - 0.5) / span
    assert abs(offset.mean() - 0.5) < 0.01
    last = t[relabelled] == T - 1
    np.testing.assert_array_equal(t_prime[last], T)
    # Some relabelled transitions reach their goal (t' = t+1): reward 0 minus the action cost.
    assert np.any(batch["reward"] > -0.99) and np.any(batch["reward"] < -1.0)


def test_final_goals_are_the_last_achieved_goal(buffer):
    eps = as_numpy(buffer.episodes)
    batch = as_numpy(sampler("final", 0.5)(jax.random.PRNGKey(2), buffer.episodes))
    check_common(batch, eps)
    e, relabelled = batch["episode"], batch["relabelled"]
    assert abs(relabelled.mean() - 0.5) < share_tolerance(0.5)
    np.testing.assert_array_equal(batch["goal"][relabelled], eps.achieved_goal[e, T][relabelled])
    np.testing.assert_array_equal(batch["goal_t"][relabelled], T)


def test_none_keeps_the_desired_goal(buffer):
    eps = as_numpy(buffer.episodes)
    batch = as_numpy(sampler("none", 0.8)(jax.random.PRNGKey(3), buffer.episodes))
    check_common(batch, eps)
    assert not batch["relabelled"].any()


def test_episodes_and_steps_are_drawn_uniformly(buffer):
    batch = as_numpy(sampler("future", 0.8)(jax.random.PRNGKey(4), buffer.episodes))
    counts = np.bincount(batch["episode"], minlength=10)
    assert np.all(counts[[3, 7, 8, 9]] == 0)
    expected = BATCH / 6
    assert np.all(np.abs(counts[[0, 1, 2, 4, 5, 6]] - expected) < 5 * np.sqrt(expected))
    step_counts = np.bincount(batch["t"], minlength=T)
    assert np.all(np.abs(step_counts - BATCH / T) < 5 * np.sqrt(BATCH / T))


def ids(state):
    """The id stored in each slot's first observation entry (-1: never written)."""
    return np.asarray(state.episodes.observation[:, 0, 0]).astype(int)


@pytest.mark.parametrize("capacity", [5, 6])  # 5: scatter path; 6 = 2·3: in-place slice path
def test_ring_insertion_wraps_around(capacity):
    n = 3
    state = replay.init_replay(spec(), capacity)
    state = state.replace(
        episodes=state.episodes.replace(observation=state.episodes.observation - 1.0)
    )
    insert = jax.jit(replay.insert)
    for call in range(5):
        episodes = make_episodes(n, seed=call)
        first_ids = jnp.arange(call * n, (call + 1) * n, dtype=jnp.float32)
        episodes = episodes.replace(observation=episodes.observation.at[:, 0, 0].set(first_ids))
        state = insert(state, episodes)
        inserted = (call + 1) * n
        assert int(state.insert_pos) == inserted % capacity
        assert int(state.size) == min(inserted, capacity)
        assert state.insert_pos.dtype == jnp.int32 and state.size.dtype == jnp.int32
    # Slot s holds the newest episode i with i ≡ s (mod capacity).
    expected = [max(i for i in range(5 * n) if i % capacity == s) for s in range(capacity)]
    np.testing.assert_array_equal(ids(state), expected)
    np.testing.assert_array_equal(state.episodes.valid, 1.0)


def test_insert_zeroes_invalid_episodes_and_keeps_them_out_of_sampling():
    episodes = make_episodes(4)
    nan_obs = episodes.observation.at[1, 3:].set(jnp.nan)
    episodes = episodes.replace(observation=nan_obs, valid=jnp.asarray([1.0, 0.0, 1.0, 1.0]))
    np.testing.assert_array_equal(replay.finite_episodes(episodes), [True, False, True, True])
    state = replay.insert(replay.init_replay(spec(), 8), episodes)
    for leaf in jax.tree.leaves(state.episodes):
        assert np.all(np.isfinite(leaf))
        assert np.all(np.asarray(leaf)[1] == 0)
    np.testing.assert_array_equal(state.episodes.valid, [1, 0, 1, 1, 0, 0, 0, 0])
    assert int(state.size) == 4


def test_too_many_episodes_for_the_buffer_raise():
    with pytest.raises(ValueError, match="do not fit"):
        replay.insert(replay.init_replay(spec(), 2), make_episodes(3))


def test_bytes_per_episode_matches_the_arrays():
    capacity = 7
    state = replay.init_replay(spec(), capacity)
    episode_bytes = sum(x.nbytes for x in jax.tree.leaves(state.episodes))
    assert replay.bytes_per_episode(spec()) * capacity == episode_bytes
    assert replay.episodes_in_bytes(spec(), episode_bytes + 1) == capacity
    # Fetch-sized episodes: a few million fit in a 78 GiB card (capacity ≫ 1e6 transitions).
    fetch = replay.EpisodeSpec(
        25, 3, 4, 100, {"obstacle_distance": jax.ShapeDtypeStruct((), jnp.float32)}
    )
    assert replay.episodes_in_bytes(fetch, 40 * 2**30) * 100 > 2e8


def test_episode_spec_from_env():
    s = replay.EpisodeSpec.from_env(PointReach(dim=3, episode_length=9))
    assert (s.observation_size, s.goal_size, s.action_size, s.episode_length) == (3, 3, 3, 9)
    assert s.reward_info == {"action_sq": jax.ShapeDtypeStruct((), jnp.float32)}
