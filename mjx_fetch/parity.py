"""Scripted-action parity between the MJX env and the Gymnasium reference.

The expert runs closed loop on Gymnasium-Robotics FetchPickAndPlace-v4 from
fixed placements; its actions are replayed open loop in the MJX env from the
same placements. Used by tests/test_parity.py and by
benchmarks/physics_variants.py to check a faster physics setting before
keeping it.
"""

from __future__ import annotations

from collections.abc import Callable

import jax
import numpy as np

from mjx_fetch.expert import expert_action
from mjx_fetch.reference import make_reference_env, place, run_actions

# (block offset from the gripper in x, y; goal offset x, y; goal lift above the table)
PLACEMENTS = (((0.10, -0.06), (-0.05, 0.08), 0.15), ((-0.08, 0.09), (0.1, -0.1), 0.25))


def reference_expert_runs(placements=PLACEMENTS, steps: int = 50) -> dict:
    """Closed-loop expert on the reference. Returns "blocks" (B, 2), "goals"
    (B, 3), "actions" (steps, B, 4), "observation" (B, steps + 1, 25) and the
    reference's table height "height"."""
    env = make_reference_env(episode_length=max(steps, 1))
    env.reset(seed=0)
    g = env.unwrapped.initial_gripper_xpos.copy()
    h = float(env.unwrapped.height_offset)
    blocks = np.array([g[:2] + np.array(b) for b, _, _ in placements])
    goals = np.array([[*(g[:2] + np.array(o)), h + lift] for _, o, lift in placements])
    observations, actions = [], []
    for block_xy, goal in zip(blocks, goals, strict=True):
        env.reset(seed=0)
        obs = place(env, block_xy, goal)
        acts = []
        for _ in range(steps):
            a = np.asarray(expert_action(obs["observation"], obs["desired_goal"]), np.float32)
            acts.append(a)
            obs, *_ = env.step(a)
        # Replaying the recorded actions reproduces the closed-loop run exactly.
        observations.append(run_actions(env, acts, block_xy, goal)["observation"])
        actions.append(np.stack(acts))
    env.close()
    return {
        "blocks": blocks,
        "goals": goals,
        "actions": np.stack(actions, axis=1),
        "observation": np.stack(observations),
        "height": h,
    }


def replay_in_mjx(reset_to: Callable, step: Callable, ref: dict, key) -> np.ndarray:
    """Replays the reference's actions with batched (vmapped) ``reset_to``/``step``;
    returns the MJX observations (B, steps + 1, obs_dim)."""
    batch = len(ref["blocks"])
    state = reset_to(jax.random.split(key, batch), ref["blocks"], ref["goals"])
    obs = [np.asarray(state.obs["observation"])]
    for a in ref["actions"]:
        state = step(state, a)
        obs.append(np.asarray(state.obs["observation"]))
    return np.stack(obs, axis=1)


def parity_errors(ref: dict, mjx_obs: np.ndarray) -> dict:
    """Max gripper error over all steps; max block error while the reference
    holds the block above the table; steps held (min over placements).

    Velocities (the observation's, x dt, in m or rad per control step): the
    max error of the grip site's (obs 20:23) and the fingers' (23:25) over
    all steps, of the block's relative to the gripper (14:17) while held, of
    the block's angular velocity (17:20) over all steps, with the reference's
    largest grip-site and block-spin components for scale.
    """
    ref_obs = ref["observation"]
    grip = np.linalg.norm(ref_obs[..., 0:3] - mjx_obs[..., 0:3], axis=-1)
    held = ref_obs[..., 5] > ref["height"] + 0.01
    block = np.linalg.norm(ref_obs[..., 3:6] - mjx_obs[..., 3:6], axis=-1)
    error = np.abs(ref_obs - mjx_obs)
    return {
        "gripper_max": float(grip.max()),
        "block_held_max": float(block[held].max()) if held.any() else float("nan"),
        "steps_held": int(held.sum(axis=1).min()),
        "reset_obs_max": float(error[:, 0, :14].max()),
        "grip_velp_max": float(error[..., 20:23].max()),
        "grip_velp_ref_max": float(np.abs(ref_obs[..., 20:23]).max()),
        "finger_vel_max": float(error[..., 23:25].max()),
        "block_velp_held_max": (
            float(error[..., 14:17][held].max()) if held.any() else float("nan")
        ),
        "block_velr_max": float(error[..., 17:20].max()),
        "block_velr_ref_max": float(np.abs(ref_obs[..., 17:20]).max()),
    }
