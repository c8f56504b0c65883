"""FetchPickAndPlace in MuJoCo MJX: pure, single-env ``reset`` and ``step``.

Batch with ``jax.vmap(env.reset)`` / ``jax.vmap(env.step)``. The semantics are
Gymnasium-Robotics' FetchPickAndPlace-v4 (gymnasium-robotics 1.4.2,
``envs/fetch/fetch_env.py``): each action moves the
mocap welded to the gripper by 0.05 * a[:3] from the gripper's current pose
and drives the fingers relative to their current opening; the obstacle of
scenario S2 is a mocap body moved kinematically inside the step.
"""

from __future__ import annotations

import functools
import warnings
import xml.etree.ElementTree as ET
from pathlib import Path

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from flax import struct
from mujoco import mjx

from mjx_fetch import rewards
from mjx_fetch.config import XML_BLOCK_HALF_SIZE, EnvConfig
from mjx_fetch.rotations import mat2euler

XML_PATH = Path(__file__).resolve().parent.parent / "xml" / "fetch_pick_and_place.xml"

ARM_JOINTS = (
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "upperarm_roll_joint",
    "elbow_flex_joint",
    "forearm_roll_joint",
    "wrist_flex_joint",
    "wrist_roll_joint",
)
# Arm pose FetchPickAndPlace-v4 settles in after its setup (read off the
# reference, mujoco 3.3.7): the gripper site is then at (1.3419, 0.7491, 0.5347).
REFERENCE_ARM_QPOS = (
    0.009950557430307292,
    -0.8256385968827359,
    -0.003624171078948939,
    1.4438947294811297,
    0.0030607215268889593,
    0.9532184994579591,
    0.0055181511480799795,
)
BLOCK_START = (1.25, 0.53, 0.425, 1.0, 0.0, 0.0, 0.0)  # free-joint qpos before settling
ROBOT_GEOMS = (
    "shoulder_pan",
    "shoulder_lift",
    "upperarm_roll",
    "elbow_flex",
    "forearm_roll",
    "wrist_flex",
    "wrist_roll",
    "palm",
    "r_finger",
    "l_finger",
)
ACTION_SCALE = 0.05  # metres of mocap displacement per unit action
# Where a target lies (FetchPickAndPlace.target_band): on the table, in the air but
# within the success radius of the table (pushing the block there can succeed), or
# higher (only a lifted block succeeds). Index = band.
TARGET_BANDS = ("on the table", "in the air, below the success radius", "in the air, above it")
LIFT_BAND = 2  # the band whose targets only a lifted block reaches
TABLE_TARGET_TOLERANCE = 1e-4  # m: a target this close to the table counts as on it
GRIPPER_QUAT_DELTA = (1.0, 0.0, 1.0, 0.0)  # added to the body quat, then normalised
SETTLE_STEPS = 10  # control steps of settling at construction, as the reference
PARKED_OBSTACLE_Z = -1.0  # S1: the obstacle waits below the floor


def _mjx_step(m: mjx.Model, d: mjx.Data) -> mjx.Data:
    """``mjx.step``, without the RuntimeWarning its tracing prints on float32.

    MJX's box-box collision writes ``jp.where(jp.isinf(dist), jp.finfo(float).max,
    dist)``: float64's max cast to the float32 distance, which numpy reports as
    "overflow encountered in cast" while the step is traced (the value becomes
    inf, the no-contact distance it stands for). Only that message is silenced.
    """
    with warnings.catch_warnings():
        warnings.filterwarnings(
            "ignore", message="overflow encountered in cast", category=RuntimeWarning
        )
        return mjx.step(m, d)


def _positions(m: mjx.Model, d: mjx.Data) -> mjx.Data:
    """The position-dependent quantities of ``d`` (kinematics, com, dofs): all that
    the observation and the next step's action read.

    reset uses this instead of mjx.forward: a step recomputes every dynamic
    quantity (contacts, constraints, accelerations) from qpos, qvel, ctrl, mocap
    and qacc_warmstart, so the full forward pass changed nothing the next step
    sees (test_env checks the steps are the same) and cost a second compiled
    copy of the collision and solver code (44 s -> 18 s to compile reset on CPU).
    """
    return mjx.com_pos(m, mjx.kinematics(m, d))


@struct.dataclass
class State:
    """One environment's state. All leaves are arrays (vmappable).

    data: the mjx.Data (after reset: positions only, see _positions).
    obs: {"observation": (obs_dim,), "achieved_goal": (3,), "desired_goal": (3,)}.
    reward, done: float32 scalars (done = 1 from step T on).
    metrics: float32 scalars (is_success, failed_to_reach, collided, reached,
    distance, obstacle_distance, physics_unstable, nonfinite_action).
    info: {"step": int32, "obstacle": {"pos": (3,), "vel": (3,)},
    "reward_info": {"obstacle_distance", "joint_speed_sq", "obstacle_contact" (S2),
    "grip_block_distance" (with c_reach > 0)}}.
    """

    data: mjx.Data
    obs: dict
    reward: jax.Array
    done: jax.Array
    metrics: dict
    info: dict


class FetchPickAndPlace:
    """The pick-and-place task with scenario S1 (no obstacle) or S2 (moving obstacle)."""

    TARGET_BANDS = TARGET_BANDS  # the names of target_band's values
    LIFT_BAND = LIFT_BAND

    def __init__(self, config: EnvConfig | None = None, xml_path: str | Path | None = None):
        self.config = config = config if config is not None else EnvConfig()
        self.mj_model = _load_model(config, Path(xml_path) if xml_path else XML_PATH)
        m = self.mj_model
        self.n_substeps = int(round(config.control_dt / m.opt.timestep))
        self.dt = self.n_substeps * float(m.opt.timestep)
        if self.n_substeps != config.n_substeps:
            raise RuntimeError(
                f"the scene's timestep {m.opt.timestep:g} gives {self.n_substeps} substeps, "
                f"EnvConfig {config.n_substeps} (XML_TIMESTEP): update mjx_fetch/config.py"
            )

        body = lambda name: m.body(name).id
        self._gripper_body = body("gripper_link")
        self._object_body = body("object0")
        self._grip_site = m.site("grip").id
        self._object_site = m.site("object0").id
        self._mocap_gripper = int(m.body_mocapid[body("mocap")])
        self._mocap_target = int(m.body_mocapid[body("target")])
        self._mocap_obstacle = int(m.body_mocapid[body("obstacle")])
        self._obstacle_geom = m.geom("obstacle").id
        self.obstacle_radius = float(m.geom_size[self._obstacle_geom, 0])
        self._block_half_size = np.asarray(m.geom_size[m.geom("object0").id], np.float32)
        # EnvConfig checked the spawn bands with these sizes, before any model.
        radius = config.resolved_obstacle_radius
        if not (
            np.isclose(self.obstacle_radius, radius)
            and np.allclose(self._block_half_size, XML_BLOCK_HALF_SIZE)
        ):
            raise RuntimeError(
                f"the scene's obstacle radius {self.obstacle_radius:g} and block half size "
                f"{self._block_half_size} are not EnvConfig's ({radius:g}, "
                f"XML_BLOCK_HALF_SIZE={XML_BLOCK_HALF_SIZE:g}): update mjx_fetch/config.py"
            )
        robot_geoms = np.zeros(m.ngeom, dtype=bool)
        robot_geoms[[m.geom(g).id for g in ROBOT_GEOMS]] = True
        self._robot_geoms = jnp.asarray(robot_geoms)
        joint = lambda name: m.joint(name)
        self._arm_qadr = np.array([joint(j).qposadr[0] for j in ARM_JOINTS])
        self._arm_dadr = np.array([joint(j).dofadr[0] for j in ARM_JOINTS])
        # Reference observation order: right finger, then left.
        self._finger_qadr = np.array([joint(f"{s}_gripper_finger_joint").qposadr[0] for s in "rl"])
        self._finger_dadr = np.array([joint(f"{s}_gripper_finger_joint").dofadr[0] for s in "rl"])
        self._block_qadr = int(joint("object0:joint").qposadr[0])
        # Actuators in XML order (left, right) -> indices into the finger arrays.
        self._actuator_finger = np.array(
            [
                list(self._finger_qadr).index(m.jnt_qposadr[m.actuator_trnid[i, 0]])
                for i in range(m.nu)
            ]
        )

        settled = _settle(m, self)
        self.initial_gripper_pos = settled.site_xpos[self._grip_site].copy()
        self.height_offset = float(settled.site_xpos[self._object_site][2])
        self.mjx_model = mjx.put_model(m)
        self._data0 = mjx.put_data(m, settled)
        # MJX's physics, jitted once per env so that JAX traces it once: every
        # program that resets or steps this env (a run's epoch and its
        # evaluation) reuses the trace, most of the time it takes to trace them.
        self._physics = jax.jit(self._substeps)
        self._positions = jax.jit(functools.partial(_positions, self.mjx_model))

        self.episode_length = config.episode_length
        self.action_size = config.action_size
        self.goal_size = 3
        self.observation_size = 25 + (9 if config.has_obstacle else 0)

    # ------------------------------------------------------------------ API

    def compute_reward(self, achieved_goal, desired_goal, reward_info):
        """The task's reward (see mjx_fetch.rewards.compute_reward); broadcasts."""
        return rewards.compute_reward(self.config, achieved_goal, desired_goal, reward_info)

    def reset(self, key: jax.Array) -> State:
        """A fresh episode: block, target and (S2) obstacle sampled from ``key``."""
        k_block, k_goal, k_obstacle = jax.random.split(key, 3)
        return self.reset_to(k_obstacle, self._sample_block_xy(k_block), self._sample_goal(k_goal))

    def reset_to(self, key: jax.Array, block_xy: jax.Array, goal: jax.Array) -> State:
        """An episode with the block at ``block_xy`` (2,) on the table and the target at
        ``goal`` (3,); ``key`` samples the obstacle. Used for parity with the reference."""
        block_xy = jnp.asarray(block_xy, jnp.float32)
        goal = jnp.asarray(goal, jnp.float32)
        obstacle = self._sample_obstacle(key, block_xy)
        d0 = self._data0
        qpos = d0.qpos.at[self._block_qadr : self._block_qadr + 2].set(block_xy)
        mocap_pos = (
            d0.mocap_pos.at[self._mocap_target]
            .set(goal)
            .at[self._mocap_obstacle]
            .set(obstacle["pos"])
        )
        data = self._positions(d0.replace(qpos=qpos, mocap_pos=mocap_pos))
        zero = jnp.zeros((), jnp.float32)
        obs, reward_info = self._observe(data, obstacle, goal, contact=zero)
        metrics = self._metrics(obs, reward_info, collided=zero, unstable=zero, nonfinite=zero)
        reward = self.compute_reward(obs["achieved_goal"], goal, reward_info)
        info = {"step": jnp.zeros((), jnp.int32), "obstacle": obstacle, "reward_info": reward_info}
        return State(data=data, obs=obs, reward=reward, done=zero, metrics=metrics, info=info)

    def step(self, state: State, action: jax.Array) -> State:
        """One control step (n_substeps physics steps). ``action`` in [-1, 1]^action_size."""
        action = jnp.asarray(action, jnp.float32).reshape(self.action_size)
        finite = jnp.isfinite(action)
        action = jnp.clip(jnp.where(finite, action, 0.0), -1.0, 1.0)
        obstacle = self._move_obstacle(state.info["obstacle"])
        data = self._apply_action(state.data, action, obstacle["pos"])

        new_data, hit = self._physics(data)
        # A non-finite physics state is never kept: the step is undone and the
        # episode flagged, so that the trainer can drop and reset it.
        blew_up = ~(jnp.isfinite(new_data.qpos).all() & jnp.isfinite(new_data.qvel).all())
        new_data = jax.tree.map(lambda new, old: jnp.where(blew_up, old, new), new_data, data)
        unstable = jnp.maximum(state.metrics["physics_unstable"], blew_up.astype(jnp.float32))

        goal = state.obs["desired_goal"]
        obs, reward_info = self._observe(new_data, obstacle, goal, contact=hit)
        collided = jnp.maximum(state.metrics["collided"], hit)
        nonfinite = state.metrics["nonfinite_action"] + (~finite.all()).astype(jnp.float32)
        metrics = self._metrics(obs, reward_info, collided, unstable, nonfinite)
        reward = self.compute_reward(obs["achieved_goal"], goal, reward_info)
        step = state.info["step"] + 1
        done = (step >= self.episode_length).astype(jnp.float32)
        info = {"step": step, "obstacle": obstacle, "reward_info": reward_info}
        return State(data=new_data, obs=obs, reward=reward, done=done, metrics=metrics, info=info)

    # ------------------------------------------------------------ internals

    def _substeps(self, data: mjx.Data) -> tuple[mjx.Data, jax.Array]:
        """n_substeps physics steps -> (data, 1.0 if the obstacle touched the robot)."""

        def substep(_, carry):
            d, hit = carry
            d = _mjx_step(self.mjx_model, d)
            return d, jnp.maximum(hit, self._obstacle_contact(d))

        # The contact flag starts from a per-env value (0 * time), not a constant:
        # under vmap a constant carry that the body makes batched sends the
        # loop body through batching twice (tracing the S2 step 15.5 s -> 11.6 s).
        return jax.lax.fori_loop(0, self.n_substeps, substep, (data, 0.0 * data.time))

    def _sample_block_xy(self, key):
        """Uniform in +-obj_range around the gripper, resampled while too close to it."""
        center = jnp.asarray(self.initial_gripper_pos[:2])
        r = self.config.obj_range

        def too_close(carry):
            _, xy = carry
            return jnp.linalg.norm(xy - center) < self.config.block_min_gripper_distance

        def draw(carry):
            k, _ = carry
            k, sub = jax.random.split(k)
            return k, center + jax.random.uniform(sub, (2,), minval=-r, maxval=r)

        _, xy = jax.lax.while_loop(too_close, draw, draw((key, center)))
        return xy

    def _sample_goal(self, key):
        k_xy, k_air, k_height = jax.random.split(key, 3)
        c = self.config
        xy = self.initial_gripper_pos[:2] + jax.random.uniform(
            k_xy, (2,), minval=-c.target_range, maxval=c.target_range
        )
        lift = jax.random.uniform(k_height, (), maxval=c.target_height_max)
        in_air = c.target_in_the_air & (jax.random.uniform(k_air) < c.target_air_probability)
        z = self.height_offset + jnp.where(in_air, lift, 0.0)
        return jnp.concatenate([xy, z[None]]).astype(jnp.float32)

    def target_band(self, goal: jax.Array) -> jax.Array:
        """The :data:`TARGET_BANDS` index (int32) of targets ``goal`` (..., 3).

        A target's height above the block's resting height decides: under
        :data:`TABLE_TARGET_TOLERANCE` it is on the table (an in-air target
        drawn that low, probability 2e-4 at the default height range, counts
        as on it too); under ``distance_threshold`` a block pushed under it
        succeeds; above, the block must be lifted.
        """
        lift = goal[..., 2] - self.height_offset
        band = jnp.where(lift < self.config.distance_threshold, 1, LIFT_BAND)
        return jnp.where(lift < TABLE_TARGET_TOLERANCE, 0, band).astype(jnp.int32)

    def _obstacle_y_bounds(self):
        y0, span = float(self.initial_gripper_pos[1]), self.config.obstacle_y_half_span
        return y0 - span, y0 + span

    def _sample_obstacle(self, key, block_xy):
        """S2: start, speed and direction; the start redrawn until its surface is
        ``obstacle_clearance`` from the grip site and ``obstacle_block_clearance``
        from the block (resting at ``block_xy``). S1: parked, still."""
        g = jnp.asarray(self.initial_gripper_pos, jnp.float32)
        if not self.config.has_obstacle:
            pos = g.at[2].set(PARKED_OBSTACLE_Z)
            return {"pos": pos, "vel": jnp.zeros(3, jnp.float32)}
        c = self.config
        kx, ky, kz, ks, kd = jax.random.split(key, 5)
        lo, hi = self._obstacle_y_bounds()

        def draw(kx, ky, kz):
            x = g[0] + jax.random.uniform(kx, minval=-c.obstacle_x_range, maxval=c.obstacle_x_range)
            y = jax.random.uniform(ky, minval=lo, maxval=hi)
            z = jax.random.uniform(kz, minval=c.obstacle_z_range[0], maxval=c.obstacle_z_range[1])
            return jnp.stack([x, y, z])

        pos = draw(kx, ky, kz)
        # Static: clearances 0 draw exactly as before the options.
        if c.obstacle_clearance > 0 or c.obstacle_block_clearance > 0:

            def too_close(carry):
                _, p = carry
                near = jnp.zeros((), bool)
                if c.obstacle_clearance > 0:
                    near |= jnp.linalg.norm(p - g) - self.obstacle_radius < c.obstacle_clearance
                if c.obstacle_block_clearance > 0:  # the gap to the resting box's surface
                    block = jnp.append(jnp.asarray(block_xy, jnp.float32), self.height_offset)
                    outside = jnp.maximum(jnp.abs(p - block) - self._block_half_size, 0.0)
                    gap = jnp.linalg.norm(outside) - self.obstacle_radius
                    near |= gap < c.obstacle_block_clearance
                return near

            def redraw(carry):
                k, _ = carry
                k, sub = jax.random.split(k)
                return k, draw(*jax.random.split(sub, 3))

            _, pos = jax.lax.while_loop(too_close, redraw, (jax.random.fold_in(key, 1), pos))
        speed = jax.random.uniform(
            ks, minval=c.obstacle_speed_range[0], maxval=c.obstacle_speed_range[1]
        )
        direction = jnp.where(jax.random.bernoulli(kd), 1.0, -1.0)
        vel = jnp.array([0.0, 1.0, 0.0], jnp.float32) * speed * direction
        return {"pos": pos.astype(jnp.float32), "vel": vel}

    def _move_obstacle(self, obstacle):
        """Constant y speed, reflected at the y bounds; x and z stay."""
        if not self.config.has_obstacle:
            return obstacle
        lo, hi = self._obstacle_y_bounds()
        y = obstacle["pos"][1] + obstacle["vel"][1] * self.dt
        vy = obstacle["vel"][1]
        over, under = y > hi, y < lo
        y = jnp.where(over, 2 * hi - y, jnp.where(under, 2 * lo - y, y))
        vy = jnp.where(over | under, -vy, vy)
        return {"pos": obstacle["pos"].at[1].set(y), "vel": obstacle["vel"].at[1].set(vy)}

    def _apply_action(self, data, action, obstacle_pos):
        """Gymnasium's mocap_set_action + ctrl_set_action, and the obstacle's new place."""
        body_pos = data.xpos[self._gripper_body]
        body_quat = data.xquat[self._gripper_body]
        quat = body_quat + jnp.asarray(GRIPPER_QUAT_DELTA)
        quat = quat / jnp.linalg.norm(quat)
        mocap_pos = data.mocap_pos.at[self._mocap_gripper].set(body_pos + ACTION_SCALE * action[:3])
        mocap_pos = mocap_pos.at[self._mocap_obstacle].set(obstacle_pos)
        mocap_quat = data.mocap_quat.at[self._mocap_gripper].set(quat)
        if self.config.action_mode == "gripper":
            finger_cmd = jnp.stack([action[3], action[3]])  # (right, left)
        else:
            finger_cmd = action[3:5]  # paper's order: right, left
        finger_q = data.qpos[self._finger_qadr]
        ctrl = (finger_q + finger_cmd)[self._actuator_finger]
        return data.replace(mocap_pos=mocap_pos, mocap_quat=mocap_quat, ctrl=ctrl)

    def _obstacle_contact(self, data):
        """1.0 if the obstacle touches any robot geom in this physics step."""
        if not self.config.obstacle_is_solid:
            return jnp.zeros((), jnp.float32)
        return jnp.any(self.obstacle_touches(data) & self._robot_geoms).astype(jnp.float32)

    def obstacle_touches(self, data) -> jnp.ndarray:
        """(ngeom,) bool: geom g is in penetrating contact with the obstacle.

        The one definition of touching the obstacle: the collision flag is its
        "any robot geom", benchmarks/collision_anatomy.py its per-geom view.
        """
        con = data._impl.contact
        other = jnp.where(
            con.geom1 == self._obstacle_geom,
            con.geom2,
            jnp.where(con.geom2 == self._obstacle_geom, con.geom1, -1),
        )
        geoms = jnp.arange(self._robot_geoms.shape[0])
        return jnp.any((con.dist < 0)[:, None] & (other[:, None] == geoms), axis=0)

    def _observe(self, data, obstacle, goal, contact):
        """The reference's 25-D observation (+ 9 obstacle features in S2) and reward info."""
        m, dt = self.mjx_model, self.dt
        grip_pos = data.site_xpos[self._grip_site]
        grip_jacp, _ = mjx.jac(m, data, grip_pos, self._gripper_body)
        grip_velp = grip_jacp.T @ data.qvel * dt
        obj_pos = data.site_xpos[self._object_site]
        obj_jacp, obj_jacr = mjx.jac(m, data, obj_pos, self._object_body)
        obj_velp = obj_jacp.T @ data.qvel * dt - grip_velp
        obj_velr = obj_jacr.T @ data.qvel * dt
        obj_rot = mat2euler(data.site_xmat[self._object_site])
        parts = [
            grip_pos,
            obj_pos,
            obj_pos - grip_pos,
            data.qpos[self._finger_qadr],
            obj_rot,
            obj_velp,
            obj_velr,
            grip_velp,
            data.qvel[self._finger_dadr] * dt,
        ]
        if self.config.has_obstacle:
            parts += [obstacle["pos"], obstacle["pos"] - grip_pos, obstacle["vel"] * dt]
            r_o = jnp.maximum(
                jnp.linalg.norm(grip_pos - obstacle["pos"]) - self.obstacle_radius, 0.0
            )
        else:
            r_o = jnp.asarray(rewards.NO_OBSTACLE_DISTANCE)
        obs = {
            "observation": jnp.concatenate(parts).astype(jnp.float32),
            "achieved_goal": obj_pos.astype(jnp.float32),
            "desired_goal": goal.astype(jnp.float32),
        }
        reward_info = {
            "obstacle_distance": r_o.astype(jnp.float32),
            "joint_speed_sq": jnp.sum(data.qvel[self._arm_dadr] ** 2).astype(jnp.float32),
        }
        if self.config.has_obstacle:  # S1 has none: no 4 bytes per stored step
            reward_info["obstacle_contact"] = contact
        if self.config.c_reach > 0:  # stored only when the reward reads it
            reward_info["grip_block_distance"] = jnp.linalg.norm(grip_pos - obj_pos).astype(
                jnp.float32
            )
        return obs, reward_info

    def _metrics(self, obs, reward_info, collided, unstable, nonfinite):
        distance = rewards.goal_distance(obs["achieved_goal"], obs["desired_goal"])
        reached = (distance < self.config.distance_threshold).astype(jnp.float32)
        return {
            **rewards.outcome(reached, collided),
            "reached": reached,
            "distance": distance.astype(jnp.float32),
            "obstacle_distance": reward_info["obstacle_distance"],
            "physics_unstable": unstable,
            "nonfinite_action": nonfinite,
        }


def _load_model(config: EnvConfig, xml_path: Path) -> mujoco.MjModel:
    if not xml_path.is_file():
        raise FileNotFoundError(f"scene XML not found: {xml_path}")
    root = ET.parse(xml_path).getroot()
    if not config.obstacle_is_solid:
        # S1 (and S2's ghost): the obstacle collides with nothing, so MJX does not test it.
        for geom in root.iter("geom"):
            if geom.get("name") == "obstacle":
                geom.set("contype", "0")
                geom.set("conaffinity", "0")
    if config.obstacle_radius is not None:
        for geom in root.iter("geom"):
            if geom.get("name") == "obstacle":
                geom.set("size", str(config.obstacle_radius))
    if config.max_contact_points is not None:
        # mujoco-mjx reads this custom numeric in collision(): per condim
        # group, only the max_contact_points most penetrating contacts are kept.
        custom = root.find("custom")
        if custom is None:
            custom = ET.SubElement(root, "custom")
        ET.SubElement(
            custom, "numeric", name="max_contact_points", data=str(config.max_contact_points)
        )
    model = mujoco.MjModel.from_xml_string(ET.tostring(root, encoding="unicode"))
    if config.timestep is not None:
        model.opt.timestep = config.timestep
    if config.solver_iterations is not None:
        model.opt.iterations = config.solver_iterations
    if config.solver_ls_iterations is not None:
        model.opt.ls_iterations = config.solver_ls_iterations
    ratio = config.control_dt / model.opt.timestep
    if abs(ratio - round(ratio)) > 1e-6:
        raise ValueError(
            f"control_dt={config.control_dt} is not a multiple of the timestep {model.opt.timestep}"
        )
    return model


def _settle(m: mujoco.MjModel, env: FetchPickAndPlace) -> mujoco.MjData:
    """The initial state: reference arm pose, block on the table, weld at rest.

    Runs on CPU MuJoCo once, as the reference's _env_setup does (10 control
    steps with the mocap holding the gripper in place).
    """
    d = mujoco.MjData(m)
    d.qpos[env._arm_qadr] = REFERENCE_ARM_QPOS
    d.qpos[env._block_qadr : env._block_qadr + 7] = BLOCK_START
    mujoco.mj_forward(m, d)
    quat = np.asarray(GRIPPER_QUAT_DELTA) / np.linalg.norm(GRIPPER_QUAT_DELTA)
    d.mocap_pos[env._mocap_gripper] = d.xpos[env._gripper_body]
    d.mocap_quat[env._mocap_gripper] = quat
    d.mocap_pos[env._mocap_obstacle] = (1.3, 0.75, PARKED_OBSTACLE_Z)
    for _ in range(SETTLE_STEPS):
        mujoco.mj_step(m, d, nstep=env.n_substeps)
    d.time = 0.0
    d.ctrl[:] = 0.0
    mujoco.mj_forward(m, d)
    return d
