"""Parity with the reference: Gymnasium-Robotics FetchPickAndPlace-v4 on CPU MuJoCo.

The scripted expert runs closed loop on the reference from a fixed placement;
its actions are then replayed open loop in the MJX env from the same
placement. The gripper must follow within 1 cm over 50 steps and the block
within 2 cm while it is held. (The expert's success rates on both sides, over
hundreds of episodes, are a benchmark: benchmarks/expert_rates.py.)
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import BATCH

from mjx_fetch import expert_action
from mjx_fetch.reference import make_reference_env, place, run_actions

STEPS = 50
# (block offset from the gripper in x, y; goal offset x, y; goal lift above the table)
PLACEMENTS = [((0.10, -0.06), (-0.05, 0.08), 0.15), ((-0.08, 0.09), (0.1, -0.1), 0.25)]


@pytest.fixture(scope="module")
def runs(s1):
    assert len(PLACEMENTS) == BATCH
    env = make_reference_env(episode_length=100)
    env.reset(seed=0)
    g = env.unwrapped.initial_gripper_xpos.copy()
    h = env.unwrapped.height_offset
    blocks = np.array([g[:2] + np.array(b) for b, _, _ in PLACEMENTS])
    goals = np.array([[*(g[:2] + np.array(o)), h + lift] for _, o, lift in PLACEMENTS])

    ref, actions = [], []
    for block_xy, goal in zip(blocks, goals, strict=True):
        env.reset(seed=0)
        obs = place(env, block_xy, goal)
        acts = []
        for _ in range(STEPS):
            a = np.asarray(expert_action(obs["observation"], obs["desired_goal"]), np.float32)
            acts.append(a)
            obs, *_ = env.step(a)
        actions.append(np.stack(acts))
        # Replaying the recorded actions reproduces the closed-loop run exactly.
        ref.append(run_actions(env, acts, block_xy, goal))
    env.close()
    actions = np.stack(actions, axis=1)  # (STEPS, B, 4)

    import jax

    state = s1.reset_to(s1.keys(0), blocks, goals)
    mjx_obs = [np.asarray(state.obs["observation"])]
    for t in range(STEPS):
        state = s1.step(state, actions[t])
        mjx_obs.append(np.asarray(state.obs["observation"]))
    mjx_obs = np.stack(mjx_obs, axis=1)  # (B, STEPS + 1, 25)
    ref_obs = np.stack([r["observation"] for r in ref])
    jax.block_until_ready(state)
    return ref_obs, mjx_obs, h


def test_gripper_follows_the_reference_within_1cm(runs):
    ref, mjx, _ = runs
    err = np.linalg.norm(ref[..., 0:3] - mjx[..., 0:3], axis=-1)
    assert err.max() < 0.01, f"max gripper error {err.max():.4f} m at step {err.argmax()}"


def test_block_follows_the_reference_within_2cm_while_held(runs):
    ref, mjx, h = runs
    held = ref[..., 5] > h + 0.01  # lifted off the table in the reference
    assert held.sum(axis=1).min() >= 10, "precondition: the expert lifts the block"
    err = np.linalg.norm(ref[..., 3:6] - mjx[..., 3:6], axis=-1)
    assert err[held].max() < 0.02, f"max block error while held {err[held].max():.4f} m"


def test_observation_layout_matches_the_reference(runs):
    ref, mjx, _ = runs
    # At reset both sides see the same scene: positions, fingers, block pose.
    np.testing.assert_allclose(mjx[:, 0, :14], ref[:, 0, :14], atol=2e-3)
