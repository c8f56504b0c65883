"""Behaviour-policy noise (baselines ``_get_actions``), with explicit noise state.

action = clip(μ(s, g) + noise, −1, 1), then with probability random_eps a
uniform action in [−1, 1]^act replaces it. Noise is Gaussian noise_eps·N(0, 1)
or an Ornstein-Uhlenbeck process x ← x − θ·x + σ·N(0, 1) (dt = 1, mean 0),
whose state x (N, act) the caller carries through the rollout and resets to
zeros at the start of each episode. Gaussian noise keeps that state untouched.
"""

from __future__ import annotations

from collections.abc import Callable

import jax
import jax.numpy as jnp

from ddpg_jax.config import DDPGConfig


def init_noise_state(num_envs: int, action_size: int) -> jax.Array:
    """(N, act) zeros: the OU process at rest."""
    return jnp.zeros((num_envs, action_size), jnp.float32)


def ou_step(key: jax.Array, noise_state: jax.Array, *, theta: float, sigma: float) -> jax.Array:
    """One OU step: (N, act) -> (N, act)."""
    return noise_state - theta * noise_state + sigma * jax.random.normal(key, noise_state.shape)


def mix_random_actions(key: jax.Array, action: jax.Array, random_eps: float) -> jax.Array:
    """Replaces each row of action (N, act) by a uniform one with probability random_eps."""
    key_pick, key_uniform = jax.random.split(key)
    pick = jax.random.uniform(key_pick, action.shape[:-1] + (1,)) < random_eps
    uniform = jax.random.uniform(key_uniform, action.shape, minval=-1.0, maxval=1.0)
    return jnp.where(pick, uniform, action)


def explore(
    key: jax.Array,
    action: jax.Array,
    noise_state: jax.Array,
    *,
    noise_type: str,
    noise_eps: float,
    random_eps: float,
    ou_theta: float = 0.15,
    ou_sigma: float = 0.2,
) -> tuple[jax.Array, jax.Array]:
    """(N, act) deterministic actions -> (N, act) behaviour actions in [-1, 1], new noise state."""
    key_noise, key_random = jax.random.split(key)
    if noise_type == "gaussian":
        noise = noise_eps * jax.random.normal(key_noise, action.shape)
    elif noise_type == "ou":
        noise_state = ou_step(key_noise, noise_state, theta=ou_theta, sigma=ou_sigma)
        noise = noise_state
    else:
        raise ValueError(f"noise_type: unknown {noise_type!r}")
    noisy = jnp.clip(action + noise, -1.0, 1.0)
    return mix_random_actions(key_random, noisy, random_eps), noise_state


def make_explore(config: DDPGConfig) -> Callable:
    """explore(key, action, noise_state) with the config's noise bound."""

    def bound(key, action, noise_state):
        return explore(
            key,
            action,
            noise_state,
            noise_type=config.noise_type,
            noise_eps=config.noise_eps,
            random_eps=config.random_eps,
            ou_theta=config.ou_theta,
            ou_sigma=config.ou_sigma,
        )

    return bound
