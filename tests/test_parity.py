"""Parity with the reference: Gymnasium-Robotics FetchPickAndPlace-v4 on CPU MuJoCo.

The scripted expert runs closed loop on the reference from fixed placements;
its actions are then replayed open loop in the MJX env from the same
placements (mjx_fetch/parity.py). The gripper must follow within 1 cm over 50
steps and the block within 2 cm while it is held. (The expert's success
rates on both sides, over hundreds of episodes, are a benchmark:
benchmarks/expert_rates.py.)
"""

from __future__ import annotations

import pytest
from conftest import BATCH

from mjx_fetch.parity import PLACEMENTS, parity_errors, reference_expert_runs, replay_in_mjx


@pytest.fixture(scope="module")
def errors(s1):
    import jax

    assert len(PLACEMENTS) == BATCH
    ref = reference_expert_runs(PLACEMENTS, steps=50)
    mjx_obs = replay_in_mjx(s1.reset_to, s1.step, ref, jax.random.PRNGKey(0))
    return parity_errors(ref, mjx_obs)


def test_gripper_follows_the_reference_within_1cm(errors):
    assert errors["gripper_max"] < 0.01, errors


def test_block_follows_the_reference_within_2cm_while_held(errors):
    assert errors["steps_held"] >= 10, "precondition: the expert lifts the block"
    assert errors["block_held_max"] < 0.02, errors


def test_observation_layout_matches_the_reference(errors):
    # At reset both sides see the same scene: positions, fingers, block pose.
    assert errors["reset_obs_max"] < 2e-3, errors


def test_velocity_observations_follow_the_reference(errors):
    # The reference's gripper moves up to 0.027 m a step along one axis.
    assert errors["grip_velp_ref_max"] > 0.02, "precondition: the expert moves fast"
    # Measured on the default physics: 0.0040, 0.0023 and 0.0009 per step. The
    # grip site's velocity without its x dt would be 0.58 off, and the block's
    # taken absolute rather than relative to the gripper 0.024 off while held.
    assert errors["grip_velp_max"] < 0.006, errors
    assert errors["finger_vel_max"] < 0.005, errors
    assert errors["block_velp_held_max"] < 0.002, errors
