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
    # Measured on the default physics: 0.0019, 0.0034 and 0.0005 per step
    # (0.0040, 0.0023 and 0.0009 on 0.008 s x 5). The grip site's velocity
    # without its x dt would be 0.58 off, and the block's taken absolute rather
    # than relative to the gripper 0.024 off while held.
    assert errors["grip_velp_max"] < 0.006, errors
    assert errors["finger_vel_max"] < 0.005, errors
    assert errors["block_velp_held_max"] < 0.002, errors
    # The block's spin: 0.039 off on the default physics (0.023 on 0.008 s x 5;
    # the reference's own largest is 0.031), all of it at the grasp step and
    # while held, where the reference itself moves 0.032 when the block starts
    # 1 mm elsewhere and MJX's gripper is 2-3.5 mm from the reference's
    # (RESULTS.md, "The block's angular velocity"). Without its x dt it would
    # be 0.75 off.
    assert errors["block_velr_ref_max"] > 0.02, "precondition: the block turns"
    assert errors["block_velr_max"] < 0.045, errors


def test_block_pose_and_velocity_observations_match_the_reference_in_free_flight(s1):
    # The velocity convention at one state, no contact and no stepping: the
    # block turned to a random orientation above the table, moving and spinning
    # (its free joint's angular velocity is in the body frame; the reference's
    # observation is the world frame's, x dt). Along the expert's trajectories
    # the block's angular velocity differs by up to 0.023 rad a step, all of it
    # from contacts at the grasp and while held (RESULTS.md, "The block's
    # angular velocity").
    import jax.numpy as jnp
    import mujoco
    import numpy as np

    from mjx_fetch.env import _positions
    from mjx_fetch.reference import make_reference_env

    rng = np.random.default_rng(0)
    quat = rng.normal(size=4)
    quat /= np.linalg.norm(quat)
    free = np.r_[[1.25, 0.53, 1.0], quat]  # 0.5 m above the table
    vel = np.array([0.1, -0.2, 0.3, 0.7, -0.4, 0.5])  # linear (world), angular (body)

    ref = make_reference_env()
    ref.reset(seed=0)
    m, d = ref.unwrapped.model, ref.unwrapped.data
    joint = m.joint("object0:joint")
    d.qpos[joint.qposadr[0] : joint.qposadr[0] + 7] = free
    d.qvel[joint.dofadr[0] : joint.dofadr[0] + 6] = vel
    mujoco.mj_forward(m, d)
    expected = ref.unwrapped._get_obs()["observation"]
    ref.close()
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, quat)
    world_spin = rot.reshape(3, 3) @ vel[3:] * 0.04
    assert np.abs(world_spin - vel[3:] * 0.04).max() > 0.01, "precondition: frames differ"
    np.testing.assert_allclose(expected[17:20], world_spin, atol=1e-9)

    env = s1.env
    d0 = env._data0
    dof = env.mj_model.jnt_dofadr[env.mj_model.joint("object0:joint").id]
    data = _positions(
        env.mjx_model,
        d0.replace(
            qpos=d0.qpos.at[env._block_qadr : env._block_qadr + 7].set(free),
            qvel=d0.qvel.at[dof : dof + 6].set(vel),
        ),
    )
    obstacle = {"pos": jnp.zeros(3), "vel": jnp.zeros(3)}
    obs, _ = env._observe(data, obstacle, jnp.zeros(3), jnp.zeros(()))
    got = np.asarray(obs["observation"])
    # Block position, rotation, spin, and its velocity (the observation's is
    # relative to the gripper, which moves a little after the reference's reset).
    for part in (slice(3, 6), slice(11, 14), slice(17, 20)):
        np.testing.assert_allclose(got[part], expected[part], atol=1e-6)
    np.testing.assert_allclose(
        got[14:17] + got[20:23], expected[14:17] + expected[20:23], atol=1e-6
    )
