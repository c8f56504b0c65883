"""HER episode buffer: episode-major device arrays, a ring over whole episodes.

All state is in :class:`ReplayState` (arrays only; the insertion position and
fill size are int32 arrays, never Python attributes), so the buffer lives
inside a jitted, donated train state. Sampling and relabelling are in her.py.

Shapes, with E episodes of T steps:

* ``observation``   (E, T+1, obs)   s_0 .. s_T
* ``achieved_goal`` (E, T+1, goal)  ag_0 .. ag_T
* ``desired_goal``  (E, T, goal)    g seen at steps 0 .. T-1
* ``action``        (E, T, act)     a_0 .. a_{T-1}
* ``reward_info``   dict of (E, T, ...): entry t comes from the state after
  step t, the one whose reward is r_t = compute_reward(ag_{t+1}, g, info_t)
* ``valid``         (E,) float32 1/0; 0 for empty slots and for dropped
  episodes (physics went non-finite), which are never sampled.
"""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct


@struct.dataclass
class Episodes:
    """A batch of E whole episodes (shapes in the module docstring)."""

    observation: jax.Array
    achieved_goal: jax.Array
    desired_goal: jax.Array
    action: jax.Array
    reward_info: dict
    valid: jax.Array

    @property
    def num_episodes(self) -> int:
        return self.valid.shape[0]

    @property
    def episode_length(self) -> int:
        return self.action.shape[1]


@struct.dataclass
class ReplayState:
    """The ring buffer: ``episodes`` holds capacity slots."""

    episodes: Episodes
    insert_pos: jax.Array  # int32 (): slot the next episode goes to
    size: jax.Array  # int32 (): filled slots, ≤ capacity

    @property
    def capacity(self) -> int:
        return self.episodes.num_episodes


@dataclasses.dataclass(frozen=True)
class EpisodeSpec:
    """Sizes of one stored episode; ``reward_info`` maps name -> ShapeDtypeStruct of one step."""

    observation_size: int
    goal_size: int
    action_size: int
    episode_length: int
    reward_info: dict

    @classmethod
    def from_env(cls, env) -> EpisodeSpec:
        """Reads the reward_info leaves from an abstract ``env.reset`` (no compute)."""
        state = jax.eval_shape(env.reset, jax.ShapeDtypeStruct((2,), jnp.uint32))
        reward_info = jax.tree.map(
            lambda x: jax.ShapeDtypeStruct(x.shape, x.dtype), state.info["reward_info"]
        )
        return cls(
            observation_size=env.observation_size,
            goal_size=env.goal_size,
            action_size=env.action_size,
            episode_length=env.episode_length,
            reward_info=reward_info,
        )


def _step_bytes(tree) -> int:
    return sum(math.prod(x.shape) * np.dtype(x.dtype).itemsize for x in jax.tree.leaves(tree))


def bytes_per_episode(spec: EpisodeSpec) -> int:
    """Device bytes one buffer slot takes."""
    t = spec.episode_length
    floats = (
        (t + 1) * (spec.observation_size + spec.goal_size)
        + t * (spec.goal_size + spec.action_size)
        + 1  # valid
    )
    return 4 * floats + t * _step_bytes(spec.reward_info)


def episodes_in_bytes(spec: EpisodeSpec, num_bytes: int) -> int:
    """How many episodes fit in ``num_bytes`` of device memory."""
    return int(num_bytes) // bytes_per_episode(spec)


def init_replay(spec: EpisodeSpec, capacity: int) -> ReplayState:
    """An empty buffer of ``capacity`` episodes (all slots invalid)."""
    c, t = capacity, spec.episode_length
    episodes = Episodes(
        observation=jnp.zeros((c, t + 1, spec.observation_size), jnp.float32),
        achieved_goal=jnp.zeros((c, t + 1, spec.goal_size), jnp.float32),
        desired_goal=jnp.zeros((c, t, spec.goal_size), jnp.float32),
        action=jnp.zeros((c, t, spec.action_size), jnp.float32),
        reward_info=jax.tree.map(lambda s: jnp.zeros((c, t, *s.shape), s.dtype), spec.reward_info),
        valid=jnp.zeros((c,), jnp.float32),
    )
    return ReplayState(
        episodes=episodes, insert_pos=jnp.zeros((), jnp.int32), size=jnp.zeros((), jnp.int32)
    )


def finite_episodes(episodes: Episodes) -> jax.Array:
    """(E,) bool: every stored number of the episode is finite."""

    def leaf_ok(x):
        if not jnp.issubdtype(x.dtype, jnp.inexact):
            return jnp.ones(x.shape[:1], bool)
        return jnp.all(jnp.isfinite(x.reshape(x.shape[0], -1)), axis=1)

    leaves = jax.tree.leaves(episodes.replace(valid=jnp.zeros_like(episodes.valid)))
    return jnp.all(jnp.stack([leaf_ok(x) for x in leaves]), axis=0)


def sanitize(episodes: Episodes) -> Episodes:
    """Zeroes every array of invalid episodes, so that no NaN ever enters the buffer."""
    keep = episodes.valid > 0

    def zero_invalid(x):
        mask = keep.reshape((-1,) + (1,) * (x.ndim - 1))
        return jnp.where(mask, x, jnp.zeros_like(x))

    return jax.tree.map(zero_invalid, episodes)


def insert(state: ReplayState, episodes: Episodes) -> ReplayState:
    """Writes N ≤ capacity episodes at slots (insert_pos + i) mod capacity, i < N.

    Invalid episodes take their slots too (zeroed, never sampled), so the ring
    advances by N each call whatever the episodes hold.
    """
    n, capacity = episodes.num_episodes, state.capacity
    if n > capacity:
        raise ValueError(f"insert: {n} episodes do not fit a buffer of {capacity}")
    episodes = sanitize(episodes)
    if capacity % n == 0:
        # insert_pos stays a multiple of n: one contiguous slice, updated in place.
        buffers = jax.tree.map(
            lambda buf, new: jax.lax.dynamic_update_slice_in_dim(
                buf, new.astype(buf.dtype), state.insert_pos, axis=0
            ),
            state.episodes,
            episodes,
        )
    else:
        slots = (state.insert_pos + jnp.arange(n, dtype=jnp.int32)) % capacity
        buffers = jax.tree.map(
            lambda buf, new: buf.at[slots].set(new.astype(buf.dtype)), state.episodes, episodes
        )
    return ReplayState(
        episodes=buffers,
        insert_pos=(state.insert_pos + n) % capacity,
        size=jnp.minimum(state.size + n, capacity),
    )
