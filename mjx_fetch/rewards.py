"""The one reward function (eq. 1-3 of the paper), used by the env and by HER.

It depends on the goal only through (achieved_goal, desired_goal), so that a
relabelled goal gives the right reward; every goal-independent quantity it
needs travels in ``reward_info`` (stored per transition by the replay buffer).
"""

from __future__ import annotations

import jax.numpy as jnp

from mjx_fetch.config import EnvConfig

# R_o reported when there is no obstacle (S1): far beyond any threshold.
NO_OBSTACLE_DISTANCE = 10.0


def goal_distance(achieved_goal: jnp.ndarray, desired_goal: jnp.ndarray) -> jnp.ndarray:
    """R_d: Euclidean distance over the last axis, (..., 3) -> (...)."""
    return jnp.linalg.norm(achieved_goal - desired_goal, axis=-1)


def compute_reward(
    config: EnvConfig,
    achieved_goal: jnp.ndarray,
    desired_goal: jnp.ndarray,
    reward_info: dict[str, jnp.ndarray],
) -> jnp.ndarray:
    """Reward for reaching ``achieved_goal`` when the goal is ``desired_goal``.

    Args:
      config: the task; selects sparse (eq. 1) or dense (eq. 2) and the gains.
      achieved_goal, desired_goal: (..., 3) block and target positions.
      reward_info: dict of (...) arrays: "obstacle_distance" (R_o, end-effector
        to obstacle surface, m), "joint_speed_sq" (||qdot||^2 of the arm) and
        "obstacle_contact" (1.0 if the obstacle touched the robot during the
        step; read only when config.collision_penalty > 0) and
        "grip_block_distance" (m; read only when config.c_reach > 0).
    Returns:
      (...) float32 rewards. Broadcasts over leading dimensions.
    """
    r_d = goal_distance(achieved_goal, desired_goal)
    r_o = jnp.asarray(reward_info["obstacle_distance"])
    if config.reward == "sparse":
        reward = -(r_d > config.distance_threshold).astype(jnp.float32)
        if config.obstacle_is_solid:
            reward = reward - (r_o < config.obstacle_threshold).astype(jnp.float32)
    else:
        reward = -config.c1 * r_d
        if config.obstacle_is_solid:
            if config.dense_obstacle_term == "literal":
                obstacle_term = r_o
            else:
                obstacle_term = jnp.maximum(config.obstacle_threshold - r_o, 0.0)
            reward = reward - config.c2 * obstacle_term
    if config.obstacle_is_solid and config.collision_penalty > 0:
        contact = jnp.asarray(reward_info["obstacle_contact"])
        reward = reward - config.collision_penalty * contact
    if config.c3 > 0:
        reward = reward - config.c3 * jnp.asarray(reward_info["joint_speed_sq"])
    if config.c_reach > 0:
        reward = reward - config.c_reach * jnp.asarray(reward_info["grip_block_distance"])
    return reward.astype(jnp.float32)


def reward_range(config: EnvConfig) -> tuple[float, float]:
    """Bounds (low, high) of one step's reward where they are known, else -inf / +inf.

    The trainer clips critic targets to [low, high] / (1 - gamma) (ddpg_jax.spec.reward_bounds).
    """
    if config.reward == "sparse" and config.c3 == 0 and config.c_reach == 0:
        if config.obstacle_is_solid:
            return -2.0 - config.collision_penalty, 0.0
        return -1.0, 0.0
    if (
        config.reward == "dense"
        and config.obstacle_is_solid
        and config.dense_obstacle_term == "literal"
    ):
        return -float("inf"), float("inf")
    return -float("inf"), 0.0


def outcome(reached: jnp.ndarray, collided: jnp.ndarray) -> dict[str, jnp.ndarray]:
    """Table I's three exclusive outcomes from per-episode flags (float 0/1).

    collided dominates (S2 success requires no collision); otherwise the
    episode either reached the target or failed to reach it.
    """
    collided = collided.astype(jnp.float32)
    reached = reached.astype(jnp.float32)
    return {
        "is_success": reached * (1.0 - collided),
        "failed_to_reach": (1.0 - reached) * (1.0 - collided),
        "collided": collided,
    }
