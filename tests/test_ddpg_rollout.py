"""PointReach and PointCarry follow the env protocol; rollouts store episodes with the right layout."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from ddpg_jax import normalizer as norm_lib
from ddpg_jax.config import DDPGConfig
from ddpg_jax.exploration import make_explore
from ddpg_jax.networks import make_networks
from ddpg_jax.point_env import PointCarry, PointReach
from ddpg_jax.rollout import make_rollout

T, N = 8, 64


def test_point_reach_protocol():
    env = PointReach(dim=3, episode_length=T, action_cost=0.1)
    state = jax.jit(env.reset)(jax.random.PRNGKey(0))
    assert set(state.obs) == {"observation", "achieved_goal", "desired_goal"}
    assert state.obs["observation"].shape == (env.observation_size,)
    assert state.obs["desired_goal"].shape == (env.goal_size,)
    assert state.reward.dtype == jnp.float32 and state.done.dtype == jnp.float32
    assert "is_success" in state.metrics and "physics_unstable" not in state.metrics
    step = jax.jit(env.step)
    action = jnp.asarray([1.0, -0.5, 3.0])
    for i in range(T):
        previous = state
        state = step(state, action)
        assert int(state.info["step"]) == i + 1
        assert float(state.done) == (1.0 if i == T - 1 else 0.0)
    moved = np.clip(previous.obs["observation"] + 0.2 * np.clip(action, -1, 1), -1, 1)
    np.testing.assert_allclose(state.obs["observation"], moved, rtol=1e-6)
    reward = env.compute_reward(
        state.obs["achieved_goal"], state.obs["desired_goal"], state.info["reward_info"]
    )
    np.testing.assert_allclose(state.reward, reward)
    np.testing.assert_allclose(state.info["reward_info"]["action_sq"], 1 + 0.25 + 1)
    # compute_reward broadcasts over leading dims.
    ag = jnp.zeros((4, 5, 3))
    assert env.compute_reward(ag, ag + 1, {"action_sq": jnp.zeros((4, 5))}).shape == (4, 5)


def carry_state(env, agent, block, goal):
    state = env.reset(jax.random.PRNGKey(0))
    data = {"agent": jnp.asarray(agent), "block": jnp.asarray(block), "goal": jnp.asarray(goal)}
    return state.replace(data=data)


def test_point_carry_moves_the_block_only_while_the_agent_holds_it():
    env = PointCarry("dense", episode_length=3)
    right = jnp.asarray([1.0, 0.0])
    # Block 0.3 away: the agent moves 0.1, the block stays.
    state = env.step(carry_state(env, [0.0, 0.0], [0.3, 0.0], [0.3, 0.4]), right)
    np.testing.assert_allclose(state.data["agent"], [0.1, 0.0], atol=1e-7)
    np.testing.assert_allclose(state.data["block"], [0.3, 0.0], atol=1e-7)
    # Within grab_radius (0.05 < 0.1): the block moves with the agent.
    state = env.step(carry_state(env, [0.0, 0.0], [0.05, 0.0], [0.3, 0.4]), 2 * right)
    np.testing.assert_allclose(state.data["block"], [0.15, 0.0], atol=1e-7)
    obs = np.asarray(state.obs["observation"])
    np.testing.assert_allclose(obs, [0.1, 0.0, 0.15, 0.0, 0.05, 0.0], atol=1e-7)
    np.testing.assert_allclose(state.obs["achieved_goal"], [0.15, 0.0], atol=1e-7)
    # Dense: minus the block's distance to the goal (0.15, 0.4 away).
    np.testing.assert_allclose(state.reward, -np.hypot(0.15, 0.4), rtol=1e-6)
    assert float(state.metrics["is_success"]) == 0.0 and float(state.done) == 0.0


def test_point_carry_with_a_grip_holds_the_block_only_while_gripping():
    env = PointCarry("sparse", grip_threshold=0.5)
    assert env.action_size == 3
    start = carry_state(env, [0.0, 0.0], [0.05, 0.0], [0.3, 0.4])
    # Within grab_radius but the grip at 0.5 (not above the threshold): the block stays.
    state = env.step(start, jnp.asarray([1.0, 0.0, 0.5]))
    np.testing.assert_allclose(state.data["agent"], [0.1, 0.0], atol=1e-7)
    np.testing.assert_allclose(state.data["block"], [0.05, 0.0], atol=1e-7)
    # Gripping: the block moves with the agent.
    state = env.step(start, jnp.asarray([1.0, 0.0, 0.9]))
    np.testing.assert_allclose(state.data["block"], [0.15, 0.0], atol=1e-7)
    # Gripping far from the block holds nothing.
    far = carry_state(env, [0.0, 0.0], [0.3, 0.0], [0.3, 0.4])
    np.testing.assert_allclose(
        env.step(far, jnp.asarray([1.0, 0.0, 1.0])).data["block"], [0.3, 0.0]
    )
    with pytest.raises(ValueError, match="grip_threshold"):
        PointCarry(grip_threshold=1.0)


def test_point_carry_with_fingers_catches_the_block_only_by_closing_around_it():
    env = PointCarry("sparse", finger_speed=24.0)
    assert (env.action_size, env.observation_size) == (3, 7)
    right, goal = [1.0, 0.0], [0.3, 0.4]

    def at_block(fingers, block=(0.05, 0.0)):  # agent at 0, fingers as given, nothing held
        state = carry_state(env, [0.0, 0.0], list(block), goal)
        extra = {"fingers": jnp.asarray(fingers), "held": jnp.asarray(False)}
        return state.replace(data={**state.data, **extra})

    # Closed fingers at the block hold nothing, whatever the command.
    for grip in (-1.0, 0.0, 0.01):
        state = env.step(at_block(0.0), jnp.asarray([*right, grip]))
        np.testing.assert_allclose(state.data["block"], [0.05, 0.0], atol=1e-7)
    # Open fingers that close at the block catch it: it moves with the agent.
    state = env.step(at_block(1.0), jnp.asarray([*right, -0.03]))  # 1 - 24 * 0.03 = 0.28
    np.testing.assert_allclose(state.data["fingers"], 0.28, atol=1e-6)
    np.testing.assert_allclose(state.data["block"], [0.15, 0.0], atol=1e-7)
    assert bool(state.data["held"]) and float(state.obs["observation"][-1]) == pytest.approx(0.28)
    # Held, it stays held under a zero command (no force needed) ...
    state = env.step(state, jnp.asarray([*right, 0.0]))
    np.testing.assert_allclose(state.data["block"], [0.25, 0.0], atol=1e-6)
    # ... and opening drops it where it is.
    state = env.step(state, jnp.asarray([*right, 0.5]))
    assert not bool(state.data["held"])
    np.testing.assert_allclose(state.data["block"], [0.25, 0.0], atol=1e-6)
    # Open fingers that stay open push nothing along.
    state = env.step(at_block(1.0), jnp.asarray([*right, 0.0]))
    np.testing.assert_allclose(state.data["block"], [0.05, 0.0], atol=1e-7)
    # Closing away from the block catches nothing.
    far = at_block(1.0, block=(0.3, 0.0))
    np.testing.assert_allclose(env.step(far, jnp.asarray([*right, -1.0])).data["block"], [0.3, 0.0])
    state = env.reset(jax.random.PRNGKey(2))
    assert float(state.data["fingers"]) == 0.0 and state.obs["observation"].shape == (7,)
    with pytest.raises(ValueError, match="finger_speed"):
        PointCarry(finger_speed=0.0)
    with pytest.raises(ValueError, match="give one"):
        PointCarry(grip_threshold=0.5, finger_speed=24.0)


def test_point_carry_rewards_and_episode_end():
    sparse, dense = PointCarry("sparse"), PointCarry("dense")
    ag = jnp.asarray([[0.0, 0.0], [0.0, 0.04], [0.0, 0.3]])
    g = jnp.zeros((3, 2))
    np.testing.assert_array_equal(sparse.compute_reward(ag, g, {}), [0.0, 0.0, -1.0])
    np.testing.assert_allclose(dense.compute_reward(ag, g, {}), [0.0, -0.04, -0.3], rtol=1e-6)
    with pytest.raises(ValueError, match="reward"):
        PointCarry("shaped")
    env = PointCarry("sparse", episode_length=2)
    state = jax.vmap(env.reset)(jax.random.split(jax.random.PRNGKey(1), 5))
    assert state.obs["observation"].shape == (5, env.observation_size)
    assert float(jnp.max(jnp.abs(state.data["block"]))) <= env.box
    for _ in range(2):
        state = jax.vmap(env.step)(state, jnp.zeros((5, 2)))
    np.testing.assert_array_equal(state.done, np.ones(5))


@pytest.fixture(scope="module")
def rollout_result():
    env = PointReach(dim=2, episode_length=T, action_cost=0.3, unstable_prob=0.3)
    config = DDPGConfig(hidden_sizes=(8,), noise_type="ou", random_eps=0.5)
    networks = make_networks(2, 2, 2, config)
    actor, _ = networks.init(jax.random.PRNGKey(0))
    rollout = jax.jit(make_rollout(env, networks, make_explore(config)), static_argnums=3)
    result = rollout(actor, norm_lib.init_normalizer(2, 2), jax.random.PRNGKey(1), N)
    return env, jax.tree.map(np.asarray, result)


def test_rollout_layout_and_rewards(rollout_result):
    env, result = rollout_result
    eps = result.episodes
    assert eps.observation.shape == (N, T + 1, 2) and eps.achieved_goal.shape == (N, T + 1, 2)
    assert eps.desired_goal.shape == (N, T, 2) and eps.action.shape == (N, T, 2)
    assert eps.reward_info["action_sq"].shape == (N, T)
    ok = eps.valid > 0
    # Point mass: s_{t+1} = clip(s_t + 0.2 a_t), so s and a are aligned as documented.
    moved = np.clip(eps.observation[:, :-1] + 0.2 * eps.action, -1, 1)
    np.testing.assert_allclose(eps.observation[ok, 1:], moved[ok], rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(eps.reward_info["action_sq"], np.sum(eps.action**2, -1), rtol=1e-5)
    # Rewards recomputed from the stored episode sum to the env's own return.
    recomputed = env.compute_reward(
        eps.achieved_goal[:, 1:], eps.desired_goal, eps.reward_info
    ).sum(axis=1)
    np.testing.assert_allclose(recomputed[ok], result.episode_return[ok], rtol=1e-5)
    assert np.all(np.abs(eps.action[ok]) <= 1)


def test_rollout_marks_unstable_episodes_invalid(rollout_result):
    _, result = rollout_result
    unstable = result.final_metrics["physics_unstable"] > 0
    assert 0 < unstable.sum() < N
    np.testing.assert_array_equal(result.episodes.valid, (~unstable).astype(np.float32))
    assert np.all(np.isnan(result.episodes.observation[unstable, -1]))
