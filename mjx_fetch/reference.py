"""The reference: Gymnasium-Robotics FetchPickAndPlace-v4 on CPU MuJoCo.

Used by the parity tests, the throughput benchmark and ``eval.py --backend
gymnasium``. Needs the ``reference`` extra (gymnasium-robotics 1.4.2, which
builds this env with mujoco 3.3.7).
"""

from __future__ import annotations

import os

import numpy as np

ENV_ID = "FetchPickAndPlace-v4"


def make_reference_env(episode_length: int = 100, reward_type: str = "sparse"):
    """A Gymnasium FetchPickAndPlace-v4 env with the given episode length."""
    os.environ.setdefault("MUJOCO_GL", "disable")
    try:
        import gymnasium as gym
        import gymnasium_robotics
    except ImportError as e:  # pragma: no cover - depends on the install
        raise ImportError(
            "the reference env needs the 'reference' extra: pip install -e '.[reference]'"
        ) from e
    gym.register_envs(gymnasium_robotics)
    env_id = ENV_ID if reward_type == "sparse" else ENV_ID.replace("-v", "Dense-v")
    return gym.make(env_id, max_episode_steps=episode_length)


def place(env, block_xy, goal) -> dict:
    """Put the block at (x, y) on the table and the target at ``goal``.

    Call right after ``env.reset()``; returns the new observation dict.
    """
    u = env.unwrapped
    qpos = u._utils.get_joint_qpos(u.model, u.data, "object0:joint").copy()
    qpos[:2] = block_xy
    u._utils.set_joint_qpos(u.model, u.data, "object0:joint", qpos)
    u.goal = np.asarray(goal, dtype=np.float64).copy()
    u._mujoco.mj_forward(u.model, u.data)
    return u._get_obs()


def run_actions(env, actions, block_xy, goal, seed: int = 0) -> dict:
    """Replay an open-loop action sequence (T, 4) from a given placement.

    Returns arrays of length T + 1 (first entry after reset): "observation",
    "achieved_goal", and the final "is_success".
    """
    env.reset(seed=seed)
    obs = place(env, block_xy, goal)
    observations, achieved = [obs["observation"]], [obs["achieved_goal"]]
    info = {}
    for a in actions:
        obs, _, _, _, info = env.step(np.asarray(a, dtype=np.float32))
        observations.append(obs["observation"])
        achieved.append(obs["achieved_goal"])
    return {
        "observation": np.stack(observations),
        "achieved_goal": np.stack(achieved),
        "is_success": float(info.get("is_success", 0.0)),
    }
