"""The MJX env: shapes, sampling ranges, obstacle motion, rewards, flags, purity."""

from __future__ import annotations

import os

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from conftest import BATCH

from mjx_fetch import EnvConfig, FetchPickAndPlace, compute_reward, expert_action
from mjx_fetch.env import TABLE_TARGET_TOLERANCE
from mjx_fetch.rewards import NO_OBSTACLE_DISTANCE, reward_range

T = 100


def _host(state):
    return jax.tree.map(
        np.asarray, (state.obs, state.metrics, state.info, state.reward, state.done)
    )


@pytest.fixture(scope="module")
def s2_episode(s2):
    """A full S2 episode of uniform random actions; env 0 gets a NaN action at step 10."""
    state = s2.reset(s2.keys(0))
    trace = [_host(state)]
    keys = jax.random.split(jax.random.PRNGKey(1), T)
    for t in range(T):
        a = jax.random.uniform(keys[t], (BATCH, s2.env.action_size), minval=-1.5, maxval=1.5)
        if t == 10:
            a = a.at[0, 1].set(jnp.nan)
        state = s2.step(state, a)
        trace.append(_host(state))
    return trace


def test_shapes_and_dtypes(s1, s2, s2_episode):
    assert (s1.env.observation_size, s2.env.observation_size) == (25, 34)
    assert s1.env.action_size == 4 and s1.env.goal_size == 3 and s1.env.episode_length == T
    obs, metrics, info, reward, done = s2_episode[-1]
    assert obs["observation"].shape == (BATCH, 34) and obs["observation"].dtype == np.float32
    for k in ("achieved_goal", "desired_goal"):
        assert obs[k].shape == (BATCH, 3) and obs[k].dtype == np.float32
    assert reward.shape == done.shape == (BATCH,)
    assert {"is_success", "failed_to_reach", "collided", "physics_unstable"} <= set(metrics)
    s1_state = s1.reset(s1.keys(0))
    assert s1_state.obs["observation"].shape == (BATCH, 25)
    # Reference layout: [3:6] is the block = achieved goal, [6:9] block - gripper.
    o = np.asarray(s1_state.obs["observation"])
    np.testing.assert_allclose(o[:, 3:6], np.asarray(s1_state.obs["achieved_goal"]))
    np.testing.assert_allclose(o[:, 6:9], o[:, 3:6] - o[:, 0:3], atol=1e-6)


def test_random_episode_stays_finite_and_consistent(s2, s2_episode):
    for t, (obs, metrics, info, reward, done) in enumerate(s2_episode):
        for k, v in obs.items():
            assert np.isfinite(v).all(), (t, k)
        assert (metrics["physics_unstable"] == 0).all()
        assert (done == float(t >= T)).all(), t
        np.testing.assert_array_equal(obs["desired_goal"], s2_episode[0][0]["desired_goal"])
        expected = s2.env.compute_reward(
            obs["achieved_goal"], obs["desired_goal"], info["reward_info"]
        )
        np.testing.assert_allclose(reward, expected)
        outcome = metrics["is_success"] + metrics["failed_to_reach"] + metrics["collided"]
        np.testing.assert_allclose(outcome, 1.0)
    final_metrics = s2_episode[-1][1]
    # The NaN action of env 0 was replaced and counted; env 1 had none.
    np.testing.assert_array_equal(final_metrics["nonfinite_action"], [1.0, 0.0])


def test_obstacle_moves_every_step_within_bounds(s2, s2_episode):
    env = s2.env
    lo, hi = env._obstacle_y_bounds()
    pos = np.stack([s[2]["obstacle"]["pos"] for s in s2_episode])  # (T+1, B, 3)
    vel = np.stack([s[2]["obstacle"]["vel"] for s in s2_episode])
    assert (pos[..., 1] >= lo - 1e-6).all() and (pos[..., 1] <= hi + 1e-6).all()
    np.testing.assert_allclose(pos[..., 0], pos[:1, :, 0].repeat(T + 1, 0))  # x fixed
    np.testing.assert_allclose(pos[..., 2], pos[:1, :, 2].repeat(T + 1, 0))  # z fixed
    dy = np.abs(np.diff(pos[..., 1], axis=0))
    assert (dy > 0).all(), "the obstacle must move every step"
    speed = np.abs(vel[0, :, 1])
    assert (dy <= speed * env.dt + 1e-6).all()
    lo_s, hi_s = env.config.obstacle_speed_range
    assert ((speed >= lo_s) & (speed <= hi_s)).all()
    # The obstacle features in the observation are the obstacle's state.
    obs = np.stack([s[0]["observation"] for s in s2_episode])
    np.testing.assert_allclose(obs[..., 25:28], pos, atol=1e-6)
    np.testing.assert_allclose(obs[..., 31:34], vel * env.dt, atol=1e-7)


def test_reset_distributions_within_ranges(s2):
    env, c = s2.env, s2.env.config
    keys = jax.random.split(jax.random.PRNGKey(7), 4000)
    block = np.asarray(jax.vmap(env._sample_block_xy)(keys))
    goal = np.asarray(jax.vmap(env._sample_goal)(keys))
    obstacle = jax.vmap(env._sample_obstacle)(keys, jnp.asarray(block))
    g = env.initial_gripper_pos
    assert (np.abs(block - g[:2]) <= c.obj_range + 1e-6).all()
    assert (np.linalg.norm(block - g[:2], axis=1) >= c.block_min_gripper_distance).all()
    assert (np.abs(goal[:, :2] - g[:2]) <= c.target_range + 1e-6).all()
    lift = goal[:, 2] - env.height_offset
    assert (lift >= -1e-6).all() and (lift <= c.target_height_max + 1e-6).all()
    on_table = np.mean(np.abs(lift) < 1e-6)
    assert abs(on_table - 0.5) < 0.04, on_table  # in the air with p = 0.5
    # target_band: on the table, in the air under the success radius (the uniform
    # height puts 0.5 * 0.05 / 0.45 = 5.6 % there), or above it.
    band = np.asarray(env.target_band(jnp.asarray(goal)))
    assert (band[np.abs(lift) < 1e-6] == 0).all()  # every target on the table
    np.testing.assert_array_equal(band == 0, lift < TABLE_TARGET_TOLERANCE)  # + 1 in 5000 low
    assert abs(np.mean(band == 1) - 0.5 * c.distance_threshold / c.target_height_max) < 0.015
    np.testing.assert_array_equal(band == 2, lift >= c.distance_threshold)
    hand = np.array([[1.3, 0.7, env.height_offset + z] for z in (0.0, 0.049, 0.051, 0.4)])
    np.testing.assert_array_equal(env.target_band(jnp.asarray(hand, jnp.float32)), [0, 1, 2, 2])
    assert len(env.TARGET_BANDS) == 3
    pos = np.asarray(obstacle["pos"])
    lo, hi = env._obstacle_y_bounds()
    assert (np.abs(pos[:, 0] - g[0]) <= c.obstacle_x_range + 1e-6).all()
    assert ((pos[:, 1] >= lo) & (pos[:, 1] <= hi)).all()
    assert ((pos[:, 2] >= c.obstacle_z_range[0]) & (pos[:, 2] <= c.obstacle_z_range[1])).all()
    # Both directions occur.
    assert 0.4 < np.mean(np.asarray(obstacle["vel"])[:, 1] > 0) < 0.6
    # reset() puts the block where the sampler says, on the table.
    state = s2.reset(s2.keys(3))
    ag = np.asarray(state.obs["achieved_goal"])
    assert (np.abs(ag[:, 2] - env.height_offset) < 1e-3).all()
    np.testing.assert_allclose(np.linalg.norm(ag[:, :2] - g[:2], axis=1) >= 0.1, True)


def _block_gap(env, pos, block_xy):
    """numpy: distance from each obstacle's surface to the resting block's box."""
    block = np.concatenate([block_xy, np.full((len(block_xy), 1), env.height_offset)], axis=1)
    outside = np.maximum(np.abs(pos - block) - env._block_half_size, 0.0)
    return np.linalg.norm(outside, axis=1) - env.obstacle_radius


def test_obstacle_clearances_redraw_spawns_near_the_gripper_and_the_block():
    base = EnvConfig(scenario="s2", obstacle_clearance=0.1, obstacle_block_clearance=0.0)
    env = FetchPickAndPlace(base)
    g = env.initial_gripper_pos
    keys = jax.random.split(jax.random.PRNGKey(7), 4000)
    block_xy = jax.jit(jax.vmap(env._sample_block_xy))(keys)
    sample = lambda e: np.asarray(jax.jit(jax.vmap(e._sample_obstacle))(keys, block_xy)["pos"])
    pos = sample(env)
    clearance = np.linalg.norm(pos - g, axis=1) - env.obstacle_radius
    assert clearance.min() >= 0.1
    c = env.config  # still inside the sampling ranges
    lo, hi = env._obstacle_y_bounds()
    assert (np.abs(pos[:, 0] - g[0]) <= c.obstacle_x_range + 1e-6).all()
    assert ((pos[:, 1] >= lo) & (pos[:, 1] <= hi)).all()
    assert ((pos[:, 2] >= c.obstacle_z_range[0]) & (pos[:, 2] <= c.obstacle_z_range[1])).all()
    # The grip-site clearance alone leaves starts overlapping the block (~3%)...
    gap = _block_gap(env, pos, np.asarray(block_xy))
    assert (gap < 0).sum() > 40, (gap < 0).sum()
    # ...which the block clearance redraws, keeping the grip site's, and changing
    # no draw that was already clear of both.
    both = sample(FetchPickAndPlace(base.replace(obstacle_block_clearance=0.03)))
    assert _block_gap(env, both, np.asarray(block_xy)).min() >= 0.03
    assert (np.linalg.norm(both - g, axis=1) - env.obstacle_radius).min() >= 0.1
    clear = gap >= 0.03
    np.testing.assert_array_equal(both[clear], pos[clear])
    assert not np.allclose(both[~clear], pos[~clear])
    # No clearance draws exactly what it drew before the options.
    default = FetchPickAndPlace(base.replace(obstacle_clearance=0.0))
    kx, ky, kz = jax.random.split(keys[0], 5)[:3]
    x = g[0] + jax.random.uniform(kx, minval=-c.obstacle_x_range, maxval=c.obstacle_x_range)
    y = jax.random.uniform(ky, minval=lo, maxval=hi)
    z = jax.random.uniform(kz, minval=c.obstacle_z_range[0], maxval=c.obstacle_z_range[1])
    drawn = default._sample_obstacle(keys[0], block_xy[0])["pos"]
    np.testing.assert_array_equal(drawn, jnp.stack([x, y, z]))
    # Checked by the config, before any model is built (a run's plan checks
    # every curriculum stage's), the obstacle's radius included.
    with pytest.raises(ValueError, match="obstacle_clearance"):
        EnvConfig(scenario="s2", obstacle_clearance=0.3)
    with pytest.raises(ValueError, match="obstacle_block_clearance=0.1.*must be below"):
        base.replace(obstacle_block_clearance=0.1)
    wide = EnvConfig(
        scenario="s2", obstacle_radius=0.1, obstacle_clearance=0.06, obstacle_block_clearance=0.0
    )
    assert wide.resolved_obstacle_radius == 0.1
    with pytest.raises(ValueError, match="obstacle radius 0.1, obstacle_block"):
        wide.replace(obstacle_block_clearance=0.015)


def test_reward_function_against_hand_computed_values():
    ag = jnp.array([0.0, 0.0, 0.0])
    dg = jnp.array([0.3, 0.4, 0.0])  # R_d = 0.5
    info = {"obstacle_distance": jnp.array(0.02), "joint_speed_sq": jnp.array(4.0)}
    cfg = EnvConfig(scenario="s2", reward="dense", c1=1.0, c2=2.0, obstacle_threshold=0.05)
    assert float(compute_reward(cfg, ag, dg, info)) == pytest.approx(-(0.5 + 2 * 0.03))
    literal = cfg.replace(dense_obstacle_term="literal")
    assert float(compute_reward(literal, ag, dg, info)) == pytest.approx(-(0.5 + 2 * 0.02))
    assert float(compute_reward(cfg.replace(reward="sparse"), ag, dg, info)) == -2.0
    assert float(compute_reward(cfg.replace(reward="sparse"), dg, dg, info)) == -1.0
    assert float(compute_reward(EnvConfig(scenario="s1"), ag, dg, info)) == -1.0
    assert float(compute_reward(EnvConfig(scenario="s1"), dg, dg, info)) == 0.0
    s1_dense = EnvConfig(scenario="s1", reward="dense", c3=0.1)
    assert float(compute_reward(s1_dense, ag, dg, info)) == pytest.approx(-(0.5 + 0.4))
    far = {"obstacle_distance": jnp.array(1.0), "joint_speed_sq": jnp.array(0.0)}
    assert float(compute_reward(cfg, ag, dg, far)) == pytest.approx(-0.5)
    # The collision penalty (off by default) charges contact, not proximity.
    touching = {**far, "obstacle_contact": jnp.array(1.0)}
    assert float(compute_reward(cfg, ag, dg, touching)) == pytest.approx(-0.5)
    sparse_c = cfg.replace(reward="sparse", collision_penalty=3.0)
    assert float(compute_reward(sparse_c, dg, dg, touching)) == pytest.approx(-3.0)
    assert float(compute_reward(sparse_c, ag, dg, {**info, "obstacle_contact": 1.0})) == -5.0
    assert float(compute_reward(sparse_c, dg, dg, {**touching, "obstacle_contact": 0.0})) == 0.0
    assert float(compute_reward(cfg.replace(collision_penalty=3.0), ag, dg, touching)) == (
        pytest.approx(-3.5)
    )
    s1_c = EnvConfig(scenario="s1", collision_penalty=3.0)  # no obstacle, no charge
    assert float(compute_reward(s1_c, dg, dg, touching)) == 0.0
    # A ghost obstacle costs nothing: no eq. 1/2 term, no collision penalty.
    ghost = sparse_c.replace(obstacle_ghost=True)
    assert float(compute_reward(ghost, ag, dg, {**info, "obstacle_contact": 1.0})) == -1.0
    assert float(compute_reward(ghost, dg, dg, {**info, "obstacle_contact": 1.0})) == 0.0
    ghost_dense = cfg.replace(obstacle_ghost=True, collision_penalty=3.0)
    assert float(compute_reward(ghost_dense, ag, dg, touching)) == pytest.approx(-0.5)
    assert float(compute_reward(ghost_dense, ag, dg, info)) == pytest.approx(-0.5)
    assert reward_range(ghost) == (-1.0, 0.0) and reward_range(sparse_c) == (-5.0, 0.0)
    # The reach term (not in the paper, off by default) charges the grip site's
    # distance to the block, in either reward, and leaves sparse unbounded below.
    reach = {**info, "grip_block_distance": jnp.array(0.2)}
    s1_reach = EnvConfig(scenario="s1", reward="dense", c_reach=0.5)
    assert float(compute_reward(s1_reach, ag, dg, reach)) == pytest.approx(-(0.5 + 0.1))
    sparse_reach = s1_reach.replace(reward="sparse")
    assert float(compute_reward(sparse_reach, dg, dg, reach)) == pytest.approx(-0.1)
    assert float(compute_reward(sparse_reach, ag, dg, reach)) == pytest.approx(-1.1)
    assert reward_range(sparse_reach) == (-float("inf"), 0.0)
    assert reward_range(EnvConfig(scenario="s1")) == (-1.0, 0.0)
    with pytest.raises(ValueError, match="c_reach must be finite and >= 0"):
        EnvConfig(c_reach=-0.1)
    # Broadcasts over leading dims (HER relabels whole batches).
    big_ag = jnp.zeros((5, 4, 3))
    big_info = {k: jnp.broadcast_to(v, (5, 4)) for k, v in info.items()}
    assert compute_reward(cfg, big_ag, dg, big_info).shape == (5, 4)
    contacts = jnp.zeros((5, 4)).at[1, 2].set(1.0)
    big = compute_reward(sparse_c, big_ag, dg, {**big_info, "obstacle_contact": contacts})
    assert big.shape == (5, 4) and float(big[1, 2]) == -5.0 and float(big[0, 0]) == -2.0


def test_reach_term_reads_the_grip_site_to_block_distance_stored_only_when_on(s1):
    state = s1.reset(s1.keys(7))
    assert "grip_block_distance" not in state.info["reward_info"]  # off: nothing stored
    one = jax.tree.map(lambda x: x[0], state)
    env = FetchPickAndPlace(EnvConfig(scenario="s1", reward="dense", c_reach=0.5))
    obs, info = jax.jit(env._observe)(
        one.data, one.info["obstacle"], one.obs["desired_goal"], jnp.zeros(())
    )
    for key, value in one.obs.items():  # S1's observation (to rounding: no vmap here)
        np.testing.assert_allclose(obs[key], value, rtol=1e-5, atol=1e-7)
    grip, block = np.asarray(obs["observation"][0:3]), np.asarray(obs["observation"][3:6])
    distance = float(info["grip_block_distance"])
    assert distance == pytest.approx(float(np.linalg.norm(grip - block)), rel=1e-6)
    assert distance > 0.05  # the block starts >= 0.1 m from the gripper in (x, y)
    goal_distance = float(np.linalg.norm(obs["achieved_goal"] - obs["desired_goal"]))
    reward = float(env.compute_reward(obs["achieved_goal"], obs["desired_goal"], info))
    assert reward == pytest.approx(-(goal_distance + 0.5 * distance), rel=1e-5)


def _with_goal_on_block(state):
    return state.replace(obs={**state.obs, "desired_goal": state.obs["achieved_goal"]})


def test_success_flag_when_block_on_target(s1):
    state = s1.reset(s1.keys(5))
    assert (np.asarray(state.metrics["distance"]) > 0.05).all(), "precondition: goal away"
    assert (np.asarray(state.reward) == -1).all()
    assert (np.asarray(state.metrics["is_success"]) == 0).all()
    state = s1.step(_with_goal_on_block(state), jnp.zeros((BATCH, 4)))
    np.testing.assert_array_equal(state.metrics["is_success"], 1.0)
    np.testing.assert_array_equal(state.metrics["failed_to_reach"], 0.0)
    np.testing.assert_array_equal(state.reward, 0.0)
    np.testing.assert_array_equal(
        state.info["reward_info"]["obstacle_distance"], NO_OBSTACLE_DISTANCE
    )


def test_collision_flag_latches_and_vetoes_success(s2):
    state = _with_goal_on_block(s2.reset(s2.keys(6)))
    grip = state.obs["observation"][:, 0:3]
    at_gripper = {"pos": grip, "vel": jnp.zeros_like(grip)}
    state = s2.step(
        state.replace(info={**state.info, "obstacle": at_gripper}), jnp.zeros((BATCH, 4))
    )
    np.testing.assert_array_equal(state.metrics["collided"], 1.0)
    np.testing.assert_array_equal(state.metrics["is_success"], 0.0)
    np.testing.assert_array_equal(state.info["reward_info"]["obstacle_distance"], 0.0)
    np.testing.assert_array_equal(state.reward, -1.0)  # sparse: block on target, R_o < delta_o
    np.testing.assert_array_equal(state.info["reward_info"]["obstacle_contact"], 1.0)
    far = {"pos": grip.at[:, 2].set(-1.0), "vel": jnp.zeros_like(grip)}
    state = s2.step(state.replace(info={**state.info, "obstacle": far}), jnp.zeros((BATCH, 4)))
    np.testing.assert_array_equal(state.metrics["collided"], 1.0)  # latched
    np.testing.assert_array_equal(state.info["reward_info"]["obstacle_contact"], 0.0)  # per step
    np.testing.assert_array_equal(state.reward, 0.0)
    np.testing.assert_array_equal(state.metrics["is_success"], 0.0)
    # Without the collision the same placement succeeds.
    fresh = _with_goal_on_block(s2.reset(s2.keys(6)))
    fresh = s2.step(fresh.replace(info={**fresh.info, "obstacle": far}), jnp.zeros((BATCH, 4)))
    np.testing.assert_array_equal(fresh.metrics["is_success"], 1.0)
    np.testing.assert_array_equal(fresh.metrics["collided"], 0.0)


def test_nonfinite_physics_is_flagged_and_not_kept(s1):
    state = s1.reset(s1.keys(8))
    wild = state.data.replace(qvel=state.data.qvel.at[0].set(1e25))
    out = s1.step(state.replace(data=wild), jnp.zeros((BATCH, 4)))
    np.testing.assert_array_equal(out.metrics["physics_unstable"], [1.0, 0.0])
    assert np.isfinite(np.asarray(out.data.qpos)).all()
    assert np.isfinite(np.asarray(out.obs["observation"])).all()


def test_same_key_same_result(s1):
    a = jnp.full((BATCH, 4), 0.5, jnp.float32)  # not weakly typed: no second compile of step
    runs = []
    for _ in range(2):
        state = s1.reset(s1.keys(11))
        for _ in range(3):
            state = s1.step(state, a)
        runs.append(jax.tree.map(np.asarray, (state.obs, state.metrics)))
    jax.tree.map(np.testing.assert_array_equal, runs[0], runs[1])


def test_batch_members_are_independent(s1):
    """Env 0 follows the same trajectory whatever its batch neighbour does."""
    k = jax.random.split(jax.random.PRNGKey(12), 3)
    traj = []
    for neighbour in (1, 2):
        state = s1.reset(jnp.stack([k[0], k[neighbour]]))
        for t in range(4):
            a = jnp.array([[0.3, -0.2, 0.1, 1.0], [(-1.0) ** (t + neighbour), 1.0, -1.0, -1.0]])
            state = s1.step(state, a)
        traj.append(np.asarray(state.obs["observation"][0]))
    np.testing.assert_array_equal(traj[0], traj[1])


def test_scripted_expert_succeeds_in_s1(s1):
    """The expert places the block within 60 steps (it then holds it there)."""
    state = s1.reset(s1.keys(21))
    for _ in range(60):
        state = s1.step(state, expert_action(state.obs["observation"], state.obs["desired_goal"]))
    np.testing.assert_array_equal(state.metrics["is_success"], 1.0)


def test_expert_action_shapes():
    obs = jnp.zeros((3, 25))
    assert expert_action(obs, jnp.ones((3, 3))).shape == (3, 4)
    assert expert_action(obs, jnp.ones((3, 3)), action_size=5).shape == (3, 5)
    a = expert_action(obs, jnp.ones((3, 3)) * 10)
    assert (jnp.abs(a) <= 1).all()


@pytest.mark.parametrize(
    "field,value",
    [
        ("scenario", "s3"),
        ("reward", "shaped"),
        ("dense_obstacle_term", "inverse"),
        ("action_mode", "joints"),
        ("episode_length", 0),
        ("distance_threshold", -0.1),
        ("c2", float("nan")),
        ("collision_penalty", -1.0),
        ("obstacle_clearance", -0.1),
        ("target_air_probability", 1.5),
        ("obstacle_z_range", (0.7, 0.5)),
        ("timestep", 0.003),
        ("solver_iterations", 0),
        ("max_contact_points", 0),
        ("obstacle_radius", 0.0),
    ],
)
def test_invalid_config_raises_naming_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        EnvConfig(**{field: value})


def test_five_dimensional_action_mode_drives_fingers_separately():
    env = FetchPickAndPlace(EnvConfig(action_mode="fingers"))
    assert env.action_size == 5 and env.observation_size == 25
    state = env._data0
    data = env._apply_action(state, jnp.array([0.0, 0.0, 0.0, 1.0, -1.0]), jnp.zeros(3))
    q = np.asarray(state.qpos[env._finger_qadr])  # (right, left)
    # Actuators are (left, right): right opens by +1, left closes by -1.
    np.testing.assert_allclose(np.asarray(data.ctrl), [q[1] - 1.0, q[0] + 1.0], atol=1e-6)


def test_only_the_contacts_that_matter_are_computed():
    """MJX computes every candidate contact each substep (max_contact_points
    only drops some after computing them): the scene's contact bits must
    leave exactly these pairs (the obstacle's only in S2)."""
    import mujoco
    from mujoco.mjx._src.collision_driver import geom_pairs  # MJX's own candidate list

    def pairs(scenario, **config):
        m = FetchPickAndPlace(EnvConfig(scenario=scenario, **config)).mj_model
        name = lambda g: mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, int(g))
        return {frozenset((name(g1), name(g2))) for g1, g2, *_ in geom_pairs(m)}

    gripper = ("palm", "r_finger", "l_finger")
    s1_pairs = {frozenset(("object0", "table")), frozenset(("object0", "floor"))}
    s1_pairs |= {frozenset((g, other)) for g in gripper for other in ("object0", "table")}
    s1_pairs -= {frozenset(("palm", "table"))}  # out of reach: excluded in the scene
    arm = ("shoulder_pan", "shoulder_lift", "upperarm_roll", "elbow_flex", "forearm_roll",
           "wrist_flex", "wrist_roll")  # fmt: skip
    obstacle_pairs = {frozenset(("obstacle", g)) for g in (*arm, *gripper, "object0")}
    assert pairs("s1") == s1_pairs
    assert pairs("s2") == s1_pairs | obstacle_pairs
    # S2's ghost obstacle touches nothing, yet S2's observation keeps its features.
    assert pairs("s2", obstacle_ghost=True) == s1_pairs
    ghost = FetchPickAndPlace(EnvConfig(scenario="s2", obstacle_ghost=True))
    assert ghost.observation_size == 34


def test_max_contact_points_caps_every_condim_group():
    """The cap reaches MJX (a custom numeric in the compiled model): by default
    at most 12 contacts per condim group, the frictionless obstacle's 11
    untouched; None keeps all 20 condim-3 candidates."""
    from mujoco import mjx

    def per_condim(env):
        return np.bincount(np.asarray(mjx.make_data(env.mjx_model)._impl.contact.dim)).tolist()

    assert per_condim(FetchPickAndPlace(EnvConfig(scenario="s2"))) == [0, 11, 0, 12, 8]
    uncapped = FetchPickAndPlace(EnvConfig(scenario="s2", max_contact_points=None))
    assert per_condim(uncapped) == [0, 11, 0, 20, 8]


def test_default_physics_is_the_scene_timestep_with_the_contact_cap(monkeypatch):
    from mjx_fetch.config import PHYSICS_VARIANTS

    default = FetchPickAndPlace(EnvConfig())
    assert default.n_substeps == 8 and abs(default.dt - 0.04) < 1e-9
    assert abs(float(default.mj_model.opt.timestep) - 0.005) < 1e-12
    assert EnvConfig(**PHYSICS_VARIANTS["contacts12"]) == EnvConfig()
    fast = FetchPickAndPlace(EnvConfig(**PHYSICS_VARIANTS["dt0.008x5,contacts12"]))
    assert fast.n_substeps == 5 and abs(fast.dt - 0.04) < 1e-9
    xml = FetchPickAndPlace(EnvConfig(**PHYSICS_VARIANTS["xml"]))
    assert xml.n_substeps == 8 and xml.config.max_contact_points is None
    # EnvConfig knows the substeps before any model (CPU cost estimates use it);
    # the env checks that its scene agrees.
    assert (EnvConfig().n_substeps, fast.config.n_substeps) == (8, 5)
    import mjx_fetch.config

    monkeypatch.setattr(mjx_fetch.config, "XML_TIMESTEP", 0.004)
    with pytest.raises(RuntimeError, match="gives 8 substeps, EnvConfig 10"):
        FetchPickAndPlace(EnvConfig(**PHYSICS_VARIANTS["xml"]))


def test_reset_computes_positions_only_and_the_next_step_does_not_miss_the_rest(s2):
    """reset skips mjx.forward (env._positions); a full forward of the reset state
    on the host (C MuJoCo) gives the same next step, so nothing the step reads
    was left stale."""
    import mujoco
    from mujoco import mjx

    env = s2.env
    state = s2.reset(s2.keys(3))
    forwarded = []
    for i in range(BATCH):
        data_i = jax.tree.map(lambda x, i=i: x[i], state.data)
        host = mjx.get_data(env.mj_model, data_i)
        mujoco.mj_forward(env.mj_model, host)
        forwarded.append(mjx.put_data(env.mj_model, host))
    stacked = jax.tree.map(lambda *x: jnp.stack(x), *forwarded)
    # The reset's dtypes, uncommitted like jit outputs (via numpy): the compiled step is reused.
    stacked = jax.tree.map(
        lambda new, old: jnp.asarray(np.asarray(new), old.dtype), stacked, state.data
    )
    full = state.replace(data=stacked)
    compiled = s2.step._cache_size()
    # The reset itself: its positions are those of the full forward pass.
    np.testing.assert_allclose(full.data.site_xpos, state.data.site_xpos, atol=1e-6)
    action = jnp.tile(jnp.array([0.5, -0.3, 0.2, 1.0], jnp.float32), (BATCH, 1))
    a, b = s2.step(state, action), s2.step(full, action)
    assert s2.step._cache_size() == compiled
    for key in ("observation", "achieved_goal"):
        np.testing.assert_allclose(a.obs[key], b.obs[key], atol=1e-5)
    np.testing.assert_allclose(a.data.qpos, b.data.qpos, atol=1e-5)
    np.testing.assert_allclose(a.data.qvel, b.data.qvel, atol=1e-4)


def test_programs_that_reset_and_step_an_env_share_one_trace_of_its_physics(s2, monkeypatch):
    """env._physics and env._positions are jitted per env: a second program of
    another batch size (as the evaluation is to the epoch) traces no MJX again."""
    import mjx_fetch.env as env_module

    def shapes(n):
        keys = jax.ShapeDtypeStruct((n, 2), jnp.uint32)
        state = jax.eval_shape(jax.vmap(s2.env.reset), keys)
        actions = jax.ShapeDtypeStruct((n, s2.env.action_size), jnp.float32)
        return jax.eval_shape(jax.vmap(s2.env.step), state, actions)

    shapes(BATCH)  # traced already by the s2 fixture's programs, or now
    traced = []
    for name in ("step", "kinematics"):
        real = getattr(env_module.mjx, name)
        monkeypatch.setattr(
            env_module.mjx, name, lambda *a, _n=name, _f=real: traced.append(_n) or _f(*a)
        )
    assert shapes(BATCH + 1).obs["observation"].shape == (BATCH + 1, 34)
    assert traced == []


def test_importing_the_packages_prints_nothing_on_stdout():
    """mujoco.mjx prints "Failed to import warp" on stdout without its Warp backend;
    mjx_fetch imports it quietly, so the scripts' JSON on stdout stays parseable."""
    import subprocess
    import sys

    code = "import mjx_fetch, ddpg_jax, brax, mujoco.mjx"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout == ""
    # A MUJOCO_GL that mujoco cannot start says so in its last line, not as
    # PyOpenGL's "'NoneType' object has no attribute" (a missing libOSMesa).
    env = {**os.environ, "MUJOCO_GL": "bogus"}
    bad = subprocess.run(
        [sys.executable, "-c", "import mjx_fetch"],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
    )
    assert bad.returncode == 1
    assert (
        bad.stderr.strip()
        .splitlines()[-1]
        .startswith("ImportError: MUJOCO_GL=bogus: mujoco could not start that OpenGL backend")
    ), bad.stderr[-2000:]


def test_tracing_the_physics_warns_nothing():
    """MJX's box-box collision casts float64's max to float32 while the step is
    traced, and numpy warned "overflow encountered in cast" on every run's first
    compile; the env silences that one message and nothing else."""
    import warnings

    env = FetchPickAndPlace(EnvConfig(scenario="s1"))  # its own physics, not yet traced
    state = jax.eval_shape(env.reset, jax.ShapeDtypeStruct((2,), jnp.uint32))
    action = jax.ShapeDtypeStruct((env.action_size,), jnp.float32)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        next_state = jax.eval_shape(env.step, state, action)
    assert next_state.obs["observation"].shape == (25,)
    with pytest.warns(RuntimeWarning, match="overflow encountered in cast"):
        np.float32(np.finfo(np.float64).max)  # the cast itself still warns outside the step


def test_unused_fields_are_those_the_task_never_reads_set_off_their_default():
    s1_sparse = EnvConfig(scenario="s1", collision_penalty=1.0, c1=2.0, obstacle_clearance=0.03)
    unused = s1_sparse.unused_fields(["collision_penalty", "c1", "obstacle_clearance", "c3"])
    assert sorted(unused) == ["c1", "collision_penalty"]  # clearance: its default; c3 is read
    assert "no obstacle" in unused["collision_penalty"] and "eq. 2" in unused["c1"]
    s1_block = EnvConfig(scenario="s1", obstacle_block_clearance=0.05)
    assert list(s1_block.unused_fields(["obstacle_block_clearance"])) == [
        "obstacle_block_clearance"
    ]
    s2_dense = EnvConfig(scenario="s2", reward="dense", collision_penalty=1.0, c1=2.0)
    assert s2_dense.unused_fields(["collision_penalty", "c1", "c2"]) == {}
