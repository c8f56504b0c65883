"""PointReach: a tiny pure-JAX goal env that follows the Fetch env's protocol.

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
