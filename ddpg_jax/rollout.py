"""Episodes of N vmapped envs under the actor: a lax.scan over the T steps.

All envs are reset at the start (no auto-reset: episodes have fixed length T)
and stepped T times. Result: :class:`replay.Episodes` (episode-major), the
env metrics of the final state (success is measured at the last step), and
the undiscounted episode return.
"""

from __future__ import annotations

from collections.abc import Callable

import jax
import jax.numpy as jnp
from flax import struct

from ddpg_jax import exploration, parallel
from ddpg_jax.networks import DDPGNetworks
from ddpg_jax.replay import Episodes, finite_episodes

UNSTABLE_METRIC = "physics_unstable"


@struct.dataclass
class RolloutResult:
    episodes: Episodes  # (N, T+1, ...) / (N, T, ...); valid (N,)
    final_metrics: dict  # name -> (N,) metrics of the state after step T
    episode_return: jax.Array  # (N,) sum of env rewards


def make_rollout(env, networks: DDPGNetworks, explore: Callable | None) -> Callable:
    """Returns rollout(actor_params, normalizer, key, num_envs) -> RolloutResult.

    ``explore(key, action, noise_state)`` (exploration.make_explore) perturbs
    the actor's actions; None runs the deterministic policy. ``num_envs`` must
    be a Python int (static under jit).
    """
    num_steps = env.episode_length

    def rollout(actor_params, normalizer, key: jax.Array, num_envs: int) -> RolloutResult:
        key_reset, key_steps = jax.random.split(key)
        state = jax.vmap(env.reset)(jax.random.split(key_reset, num_envs))
        noise = exploration.init_noise_state(num_envs, env.action_size)
        # Under shard_map (per-device keys) the carry must be per-device from the start.
        state, noise = parallel.vary_like((state, noise), key)

        def step(carry, step_key):
            state, noise = carry
            obs = state.obs
            action = networks.policy(
                actor_params, normalizer, obs["observation"], obs["desired_goal"]
            )
            if explore is not None:
                action, noise = explore(step_key, action, noise)
            next_state = jax.vmap(env.step)(state, action)
            unstable = next_state.metrics.get(UNSTABLE_METRIC, jnp.zeros((num_envs,)))
            record = {
                "observation": obs["observation"],
                "achieved_goal": obs["achieved_goal"],
                "desired_goal": obs["desired_goal"],
                "action": action,
                "reward_info": next_state.info["reward_info"],
                "reward": next_state.reward,
                "unstable": unstable,
            }
            return (next_state, noise), record

        (final, _), steps = jax.lax.scan(
            step, (state, noise), jax.random.split(key_steps, num_steps)
        )
        # (T, N, ...) -> (N, T, ...)
        steps = jax.tree.map(lambda x: jnp.swapaxes(x, 0, 1), steps)

        def with_last(per_step, last):
            return jnp.concatenate([per_step, last[:, None]], axis=1)

        episodes = Episodes(
            observation=with_last(steps["observation"], final.obs["observation"]),
            achieved_goal=with_last(steps["achieved_goal"], final.obs["achieved_goal"]),
            desired_goal=steps["desired_goal"],
            action=steps["action"],
            reward_info=steps["reward_info"],
            valid=jnp.ones((num_envs,), jnp.float32),
        )
        stable = jnp.max(steps["unstable"], axis=1) == 0
        valid = (stable & finite_episodes(episodes)).astype(jnp.float32)
        return RolloutResult(
            episodes=episodes.replace(valid=valid),
            final_metrics=dict(final.metrics),
            episode_return=jnp.sum(steps["reward"], axis=1),
        )

    return rollout
