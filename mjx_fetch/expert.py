"""A scripted pick-and-place controller: a function of the observation alone.

It proves the scene works (block grasped, lifted and carried) and is the
baseline every learned policy is compared with. It ignores the obstacle.
Works on the 25-D reference layout, so it drives Gymnasium's env as well.
"""

from __future__ import annotations

import jax.numpy as jnp

GAIN = 10.0  # action per metre of position error (saturates at 10 cm)
HOVER = 0.05  # approach height above the block, m
ALIGNED_XY = 0.012  # gripper above the block when closer than this in (x, y)
AT_BLOCK_Z = 0.015  # gripper low enough to grasp
OPEN = 0.09  # finger opening (sum of both) that counts as open


def expert_action(observation: jnp.ndarray, desired_goal: jnp.ndarray, action_size: int = 4):
    """Action in [-1, 1]^action_size for one observation (..., obs_dim).

    Phases, decided from the state each step (no memory): open and hover above
    the block; descend; close; once the fingers hold the block, carry it to
    the goal.
    """
    grip = observation[..., 0:3]
    rel = observation[..., 6:9]  # block - gripper
    opening = observation[..., 9] + observation[..., 10]
    block = grip + rel

    aligned = jnp.linalg.norm(rel[..., :2], axis=-1) < ALIGNED_XY
    low = jnp.abs(rel[..., 2]) < AT_BLOCK_Z
    near = jnp.linalg.norm(rel, axis=-1) < 0.03
    # Fingers closed on the block: opening about the block's width (0.048).
    holding = near & (opening < 0.056) & (opening > 0.03)
    is_open = opening > OPEN

    hover = block + jnp.array([0.0, 0.0, HOVER])
    target = jnp.where(
        holding[..., None],
        desired_goal,
        jnp.where((aligned & is_open)[..., None] | (aligned & low)[..., None], block, hover),
    )
    move = jnp.clip(GAIN * (target - grip), -1.0, 1.0)
    grasping = aligned & low
    move = jnp.where((grasping & ~holding)[..., None], 0.0, move)  # stand still while closing
    fingers = jnp.where(grasping | holding, -1.0, 1.0)
    fingers = jnp.stack([fingers] * (action_size - 3), axis=-1)
    return jnp.concatenate([move, fingers], axis=-1)
