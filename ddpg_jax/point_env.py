"""Tiny pure-JAX goal envs that follow the Fetch env's protocol.

PointReach (below) moves a point to a goal. PointCarry, further down, asks
the point to fetch a block and carry it to the goal, so that, as in Fetch,
the goal says where the block must go and nothing about the approach.

PointReach.

A point in [-1, 1]^dim moves by step_size·clip(a, -1, 1) per step (then is
clipped to the box); start and goal are uniform in the box. Sparse reward
r = -[‖ag − g‖ > distance_threshold] − action_cost·‖a‖², where ‖a‖² reaches
compute_reward through ``info["reward_info"]["action_sq"]`` (a goal-independent
quantity, as the Fetch env's obstacle distance). Success is measured at the
final step; episodes last ``episode_length`` steps and never reset themselves.

With the default 2-D box and threshold 0.05 a random policy ends within the
threshold in well under 1% of episodes, so without relabelling the sparse
reward rarely says anything; with HER every transition teaches how to reach
the goal it happened to achieve.

``unstable_prob`` > 0 (tests only) adds ``metrics["physics_unstable"]``: such
episodes turn their position into NaN from half-way on, like a diverging
physics step.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct

from ddpg_jax.config import DDPGConfig

# DDPG settings that learn PointReach in seconds on a CPU (tests/test_ddpg_learning.py);
# benchmarks/dense_toy.py runs PointCarry on them with more envs and updates.
TOY_CONFIG = DDPGConfig(
    hidden_sizes=(64, 64),
    actor_lr=1e-3,
    critic_lr=1e-3,
    polyak=0.9,
    batch_size=256,
    n_batches=20,
    n_cycles=5,
    num_envs=16,
    buffer_size=100_000,
    n_test_rollouts=1000,
)


@struct.dataclass
class State:
    """One env's state: obs {observation, achieved_goal, desired_goal} (dim,) each."""

    data: dict
    obs: dict
    reward: jax.Array
    done: jax.Array
    metrics: dict
    info: dict


class PointReach:
    def __init__(
        self,
        dim: int = 2,
        episode_length: int = 16,
        step_size: float = 0.2,
        distance_threshold: float = 0.05,
        action_cost: float = 0.0,
        unstable_prob: float = 0.0,
    ):
        self.dim = dim
        self.episode_length = episode_length
        self.step_size = step_size
        self.distance_threshold = distance_threshold
        self.action_cost = action_cost
        self.unstable_prob = unstable_prob

    @property
    def observation_size(self) -> int:
        return self.dim

    @property
    def goal_size(self) -> int:
        return self.dim

    @property
    def action_size(self) -> int:
        return self.dim

    def compute_reward(self, achieved_goal, desired_goal, reward_info) -> jax.Array:
        """(..., dim), (..., dim), {"action_sq": (...)} -> (...,) float32."""
        distance = jnp.linalg.norm(achieved_goal - desired_goal, axis=-1)
        miss = (distance > self.distance_threshold).astype(jnp.float32)
        return -miss - self.action_cost * reward_info["action_sq"]

    def _success(self, position, goal) -> jax.Array:
        distance = jnp.linalg.norm(position - goal, axis=-1)
        return (distance <= self.distance_threshold).astype(jnp.float32)

    def _obs(self, position, goal) -> dict:
        return {"observation": position, "achieved_goal": position, "desired_goal": goal}

    def _metrics(self, position, goal, broken) -> dict:
        metrics = {"is_success": self._success(position, goal)}
        if self.unstable_prob > 0:
            metrics["physics_unstable"] = broken.astype(jnp.float32)
        return metrics

    def reset(self, key: jax.Array) -> State:
        key_pos, key_goal, key_unstable = jax.random.split(key, 3)
        position = jax.random.uniform(key_pos, (self.dim,), minval=-1.0, maxval=1.0)
        goal = jax.random.uniform(key_goal, (self.dim,), minval=-1.0, maxval=1.0)
        unstable = jax.random.uniform(key_unstable) < self.unstable_prob
        data = {"position": position, "goal": goal, "unstable": unstable}
        zero = jnp.zeros((), jnp.float32)
        return State(
            data=data,
            obs=self._obs(position, goal),
            reward=zero,
            done=zero,
            metrics=self._metrics(position, goal, jnp.zeros((), bool)),
            info={"reward_info": {"action_sq": zero}, "step": jnp.zeros((), jnp.int32)},
        )

    def step(self, state: State, action: jax.Array) -> State:
        action = jnp.clip(action, -1.0, 1.0)
        step = state.info["step"] + 1
        position = jnp.clip(state.data["position"] + self.step_size * action, -1.0, 1.0)
        broken = state.data["unstable"] & (step >= self.episode_length // 2)
        position = jnp.where(broken, jnp.nan, position)
        goal = state.data["goal"]
        reward_info = {"action_sq": jnp.sum(jnp.square(action))}
        return State(
            data={**state.data, "position": position},
            obs=self._obs(position, goal),
            reward=self.compute_reward(position, goal, reward_info),
            done=(step >= self.episode_length).astype(jnp.float32),
            metrics=self._metrics(position, goal, broken),
            info={"reward_info": reward_info, "step": step},
        )


class PointCarry:
    """A point that carries a block to a goal: Fetch's pick-and-place in two dimensions.

    The agent (point p) moves by step_size·clip(a[:2], -1, 1) per step, clipped to
    [-1, 1]^2. A block b that is within ``grab_radius`` of p at the start of a
    step moves with p during it; otherwise it stays put. Agent, block and goal
    start uniform in [-box, box]^2. The goal is for the block (achieved_goal = b);
    the observation is (p, b, b - p), as Fetch's gripper, block and relative
    positions. ``reward``: "sparse" is eq. 1 without the obstacle,
    -[‖b − g‖ > distance_threshold]; "dense" is eq. 2's block term, -‖b − g‖.
    Neither says anything about the approach to the block, which is what makes
    Fetch's dense reward hard (benchmarks/dense_toy.py).

    ``grip_threshold`` (None: off) adds Fetch's grasp: a third action, the
    grip, and the block is held only while it is within grab_radius *and*
    the grip exceeds the threshold (0.5: a quarter of uniform random
    actions grip).

    ``finger_speed`` (None: off; not with ``grip_threshold``) adds Fetch's
    grasp as Fetch's fingers work: the third action moves an opening
    o in [0, 1] by finger_speed·a[2] a step, relative to where the fingers
    are (Fetch drives them by ctrl = q + a[3]); o starts at 0, closed. The
    block is caught when the fingers close (o from ≥ 1/2 to < 1/2) with it
    within grab_radius, carried while they stay closed, and dropped when
    they open. Closed fingers stay closed under a[2] ≤ 0, so holding costs
    the actor's action penalty next to nothing; what has to be learnt is
    the order: open, reach, close. Fetch's fingers, which also carry
    momentum from step to step, cross their 5 cm travel in two steps under
    a[3] = 0.1 and in three under 0.04, so about 5-12 is Fetch's scale
    (benchmarks/NOTES.md, v31). The observation gains o.
    """

    goal_size = 2

    def __init__(
        self,
        reward: str = "sparse",
        episode_length: int = 32,
        step_size: float = 0.1,
        grab_radius: float = 0.1,
        distance_threshold: float = 0.05,
        box: float = 0.5,
        grip_threshold: float | None = None,
        finger_speed: float | None = None,
    ):
        if reward not in ("sparse", "dense"):
            raise ValueError(f"reward: {reward!r} is not 'sparse' or 'dense'")
        if grip_threshold is not None and not -1.0 <= grip_threshold < 1.0:
            raise ValueError(f"grip_threshold: {grip_threshold} must be None or in [-1, 1)")
        if finger_speed is not None and not finger_speed > 0:
            raise ValueError(f"finger_speed: {finger_speed} must be None or above 0")
        if grip_threshold is not None and finger_speed is not None:
            raise ValueError("grip_threshold and finger_speed are two grasps: give one")
        self.grip_threshold = grip_threshold
        self.finger_speed = finger_speed
        self.action_size = 2 if grip_threshold is None and finger_speed is None else 3
        self.observation_size = 6 if finger_speed is None else 7
        self.reward = reward
        self.episode_length = episode_length
        self.step_size = step_size
        self.grab_radius = grab_radius
        self.distance_threshold = distance_threshold
        self.box = box

    def compute_reward(self, achieved_goal, desired_goal, reward_info) -> jax.Array:
        """(..., 2), (..., 2), {} -> (...,) float32."""
        distance = jnp.linalg.norm(achieved_goal - desired_goal, axis=-1)
        if self.reward == "dense":
            return -distance
        return -(distance > self.distance_threshold).astype(jnp.float32)

    def _state(self, data: dict, reward, step) -> State:
        agent, block, goal = data["agent"], data["block"], data["goal"]
        distance = jnp.linalg.norm(block - goal)
        observation = [agent, block, block - agent]
        if self.finger_speed is not None:
            observation.append(data["fingers"][None])
        return State(
            data=data,
            obs={
                "observation": jnp.concatenate(observation),
                "achieved_goal": block,
                "desired_goal": goal,
            },
            reward=reward,
            done=(step >= self.episode_length).astype(jnp.float32),
            metrics={"is_success": (distance <= self.distance_threshold).astype(jnp.float32)},
            info={"reward_info": {}, "step": step},
        )

    def reset(self, key: jax.Array) -> State:
        agent, block, goal = jax.random.uniform(key, (3, 2), minval=-self.box, maxval=self.box)
        data = {"agent": agent, "block": block, "goal": goal}
        if self.finger_speed is not None:
            data = {**data, "fingers": jnp.zeros(()), "held": jnp.zeros((), bool)}
        return self._state(data, jnp.zeros((), jnp.float32), jnp.zeros((), jnp.int32))

    def step(self, state: State, action: jax.Array) -> State:
        agent, block = state.data["agent"], state.data["block"]
        action = jnp.clip(action, -1.0, 1.0)
        moved = jnp.clip(agent + self.step_size * action[:2], -1.0, 1.0)
        in_reach = jnp.linalg.norm(block - agent) < self.grab_radius
        held = in_reach
        data = {**state.data}
        if self.grip_threshold is not None:
            held = in_reach & (action[2] > self.grip_threshold)
        if self.finger_speed is not None:
            was_open = state.data["fingers"] >= 0.5
            fingers = jnp.clip(state.data["fingers"] + self.finger_speed * action[2], 0.0, 1.0)
            closed = fingers < 0.5
            held = closed & (state.data["held"] | (was_open & in_reach))
            data.update(fingers=fingers, held=held)
        block = jnp.where(held, block + moved - agent, block)
        data.update(agent=moved, block=block)
        reward = self.compute_reward(block, data["goal"], {})
        return self._state(data, reward, state.info["step"] + 1)
