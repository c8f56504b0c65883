"""Actor μ(s, g) and critic Q(s, g, a) MLPs, with input normalisation.

Both networks see ``concat(norm(observation), norm(goal))`` (the critic also
the action, which needs no scaling since max_u = 1); weights are Glorot-uniform
as in baselines (TF's xavier initializer), biases zero, activations ReLU.
With ``compute_dtype`` bfloat16 the hidden layers compute in bfloat16 on
float32 parameters (mixed precision); the output layers compute in float32
either way, since bfloat16's 8-bit mantissa would round a Q-value between
-32 and -64 to steps of 0.25 (0.5 below -64; the sparse return reaches
-1/(1-γ), -50 at T = 50 and -100 at T = 100), as coarse as the TD errors the
critic learns from.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any

import flax.linen as nn
import jax
import jax.numpy as jnp

from ddpg_jax import normalizer as norm_lib
from ddpg_jax.config import DDPGConfig


def _dense(features: int, dtype) -> nn.Dense:
    return nn.Dense(
        features,
        kernel_init=nn.initializers.glorot_uniform(),
        dtype=dtype,
        param_dtype=jnp.float32,
    )


class Actor(nn.Module):
    """(..., in) -> (..., action_size) in [-1, 1] (tanh output)."""

    hidden_sizes: Sequence[int]
    action_size: int
    dtype: Any = jnp.float32

    @nn.compact
    def __call__(self, x: jax.Array) -> jax.Array:
        for width in self.hidden_sizes:
            x = nn.relu(_dense(width, self.dtype)(x))
        head = _dense(self.action_size, jnp.float32)
        return jnp.tanh(head(x.astype(jnp.float32)))


class Critic(nn.Module):
    """(..., in), (..., action_size) -> (...,) linear Q-value."""

    hidden_sizes: Sequence[int]
    dtype: Any = jnp.float32

    @nn.compact
    def __call__(self, x: jax.Array, action: jax.Array) -> jax.Array:
        x = jnp.concatenate([x, action], axis=-1)
        for width in self.hidden_sizes:
            x = nn.relu(_dense(width, self.dtype)(x))
        return _dense(1, jnp.float32)(x.astype(jnp.float32))[..., 0]


@dataclasses.dataclass(frozen=True)
class DDPGNetworks:
    """The two modules plus the input pipeline they share; pure methods only."""

    actor: Actor
    critic: Critic
    observation_size: int
    goal_size: int
    action_size: int
    clip_obs: float
    norm_clip: float

    def init(self, key: jax.Array) -> tuple[dict, dict]:
        """Returns (actor_params, critic_params)."""
        actor_key, critic_key = jax.random.split(key)
        x = jnp.zeros((1, self.observation_size + self.goal_size), jnp.float32)
        action = jnp.zeros((1, self.action_size), jnp.float32)
        actor_params = self.actor.init(actor_key, x)
        critic_params = self.critic.init(critic_key, x, action)
        return actor_params, critic_params

    def inputs(self, normalizer, observation: jax.Array, goal: jax.Array) -> jax.Array:
        """(..., obs), (..., goal) -> (..., obs + goal), clipped and normalised."""
        return norm_lib.normalize(
            normalizer, observation, goal, clip_obs=self.clip_obs, norm_clip=self.norm_clip
        )

    def policy(
        self, actor_params, normalizer, observation: jax.Array, goal: jax.Array
    ) -> jax.Array:
        """Deterministic action μ(s, g): (..., obs), (..., goal) -> (..., action) in [-1, 1]."""
        return self.actor.apply(actor_params, self.inputs(normalizer, observation, goal))

    def q_value(
        self,
        critic_params,
        normalizer,
        observation: jax.Array,
        goal: jax.Array,
        action: jax.Array,
    ) -> jax.Array:
        """Q(s, g, a): (..., obs), (..., goal), (..., action) -> (...,)."""
        return self.critic.apply(critic_params, self.inputs(normalizer, observation, goal), action)


def make_networks(
    observation_size: int, goal_size: int, action_size: int, config: DDPGConfig
) -> DDPGNetworks:
    dtype = jnp.dtype(config.compute_dtype)
    return DDPGNetworks(
        actor=Actor(hidden_sizes=config.hidden_sizes, action_size=action_size, dtype=dtype),
        critic=Critic(hidden_sizes=config.hidden_sizes, dtype=dtype),
        observation_size=observation_size,
        goal_size=goal_size,
        action_size=action_size,
        clip_obs=config.clip_obs,
        norm_clip=config.norm_clip,
    )
