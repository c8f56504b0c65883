"""HER transition sampler (baselines ``her_sampler``), pure and jit-able.

A transition (e, t) is drawn uniformly over valid episodes and t ∈ {0..T-1}.
With probability future_p its goal is replaced:

* 'future': by ag[e, t'] with t' uniform in {t+1, .., T}. ag has T+1 entries
  and ag[t'] is the goal achieved *after* action t'-1, so t' = t+1 (the goal
  the transition itself reaches) is included and t' = t is not.
* 'final': by ag[e, T].
* 'none': never (future_p is ignored).

The reward is always recomputed, r = compute_reward(ag[e, t+1], goal,
reward_info[e, t]), so relabelled and original transitions use the one reward
function of the env.
"""

from __future__ import annotations

from collections.abc import Callable

import jax
import jax.numpy as jnp

from ddpg_jax.replay import Episodes


def sample_transitions(
    key: jax.Array,
    episodes: Episodes,
    batch_size: int,
    *,
    strategy: str,
    future_p: float,
    compute_reward: Callable,
) -> dict[str, jax.Array]:
    """Draws ``batch_size`` relabelled transitions from ``episodes``.

    Episodes are weighted by ``episodes.valid``; if none is valid the draws
    fall on episode 0 and the batch's ``valid`` entries are 0.

    Returns a dict of (B, ...) arrays: observation, achieved_goal, goal, action,
    reward (B,), next_observation, next_achieved_goal, and for diagnostics
    relabelled (B,) bool, episode, t, goal_t (B,) int32 (goal_t: the t' whose
    ag became the goal, -1 if not relabelled), valid (B,) float32.
    """
    if strategy not in ("future", "final", "none"):
        raise ValueError(f"strategy: unknown HER strategy {strategy!r}")
    num_steps = episodes.episode_length
    key_e, key_t, key_her, key_future = jax.random.split(key, 4)

    episode = jax.random.choice(
        key_e, episodes.num_episodes, (batch_size,), p=episodes.valid
    ).astype(jnp.int32)
    t = jax.random.randint(key_t, (batch_size,), 0, num_steps, dtype=jnp.int32)

    if strategy == "none" or future_p <= 0.0:
        relabelled = jnp.zeros((batch_size,), bool)
        goal_t = jnp.full((batch_size,), -1, jnp.int32)
    else:
        relabelled = jax.random.uniform(key_her, (batch_size,)) < future_p
        if strategy == "future":
            # randint's upper bound is exclusive: t' ∈ {t+1, .., T}.
            future_t = jax.random.randint(
                key_future, (batch_size,), t + 1, num_steps + 1, dtype=jnp.int32
            )
        else:
            future_t = jnp.full((batch_size,), num_steps, jnp.int32)
        goal_t = jnp.where(relabelled, future_t, -1)

    desired = episodes.desired_goal[episode, t]
    achieved_later = episodes.achieved_goal[episode, jnp.maximum(goal_t, 0)]
    goal = jnp.where(relabelled[:, None], achieved_later, desired)

    next_achieved_goal = episodes.achieved_goal[episode, t + 1]
    reward_info = jax.tree.map(lambda x: x[episode, t], episodes.reward_info)
    reward = compute_reward(next_achieved_goal, goal, reward_info)

    return {
        "observation": episodes.observation[episode, t],
        "achieved_goal": episodes.achieved_goal[episode, t],
        "goal": goal,
        "action": episodes.action[episode, t],
        "reward": jnp.asarray(reward, jnp.float32).reshape(batch_size),
        "next_observation": episodes.observation[episode, t + 1],
        "next_achieved_goal": next_achieved_goal,
        "relabelled": relabelled,
        "episode": episode,
        "t": t,
        "goal_t": goal_t,
        "valid": episodes.valid[episode],
    }
