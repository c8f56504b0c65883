"""DDPG losses as pure functions of parameters and a transition batch.

Critic: mean((Q(s, g, a) − y)²), y = r + γ Q'(s', g, μ'(s', g)), y held
constant, clipped when ``clip_target`` to ``target_bounds`` (default [−1/(1−γ), 0],
baselines' range for rewards in [−1, 0]), and no done mask: episodes end by time limit only, so s' is never terminal.
Actor: −mean(Q(s, g, μ(s, g))) + action_l2 · mean(μ(s, g)²) (max_u = 1).

Batches are the dicts of her.sample_transitions: observation (B, obs),
goal (B, goal), action (B, act), reward (B,), next_observation (B, obs).
"""

from __future__ import annotations

from collections.abc import Callable

import jax
import jax.numpy as jnp

from ddpg_jax.networks import DDPGNetworks


def critic_target(
    target_actor_params,
    target_critic_params,
    normalizer,
    batch: dict,
    *,
    networks: DDPGNetworks,
    gamma: float,
    clip_target: bool,
    target_bounds: tuple[float, float] | None = None,
) -> jax.Array:
    """y (B,), without gradient; ``target_bounds`` (low, high), None: (−1/(1−γ), 0)."""
    next_action = networks.policy(
        target_actor_params, normalizer, batch["next_observation"], batch["goal"]
    )
    next_q = networks.q_value(
        target_critic_params, normalizer, batch["next_observation"], batch["goal"], next_action
    )
    target = batch["reward"] + gamma * next_q
    if clip_target:
        low, high = (-1.0 / (1.0 - gamma), 0.0) if target_bounds is None else target_bounds
        target = jnp.clip(target, low, high)
    return jax.lax.stop_gradient(target)


def critic_loss(
    critic_params,
    target_actor_params,
    target_critic_params,
    normalizer,
    batch: dict,
    *,
    networks: DDPGNetworks,
    gamma: float,
    clip_target: bool,
    target_bounds: tuple[float, float] | None = None,
) -> tuple[jax.Array, dict]:
    """Returns (loss, {"q": mean Q(s, a), "target": mean y})."""
    target = critic_target(
        target_actor_params,
        target_critic_params,
        normalizer,
        batch,
        networks=networks,
        gamma=gamma,
        clip_target=clip_target,
        target_bounds=target_bounds,
    )
    q = networks.q_value(
        critic_params, normalizer, batch["observation"], batch["goal"], batch["action"]
    )
    loss = jnp.mean(jnp.square(q - target))
    return loss, {"q": jnp.mean(q), "target": jnp.mean(target)}


def actor_loss(
    actor_params,
    critic_params,
    normalizer,
    batch: dict,
    *,
    networks: DDPGNetworks,
    action_l2: float,
) -> tuple[jax.Array, dict]:
    """Returns (loss, {"q_policy": mean Q(s, μ(s))}); gradients flow into actor_params only."""
    action = networks.policy(actor_params, normalizer, batch["observation"], batch["goal"])
    q = networks.q_value(critic_params, normalizer, batch["observation"], batch["goal"], action)
    loss = -jnp.mean(q) + action_l2 * jnp.mean(jnp.square(action))
    return loss, {"q_policy": jnp.mean(q)}


def make_losses(
    networks: DDPGNetworks,
    *,
    gamma: float,
    clip_target: bool,
    action_l2: float,
    target_bounds: tuple[float, float] | None = None,
) -> tuple[Callable, Callable]:
    """(critic_loss_fn, actor_loss_fn) with the hyper-parameters bound (brax's make_losses)."""

    def critic_loss_fn(critic_params, target_actor_params, target_critic_params, normalizer, batch):
        return critic_loss(
            critic_params,
            target_actor_params,
            target_critic_params,
            normalizer,
            batch,
            networks=networks,
            gamma=gamma,
            clip_target=clip_target,
            target_bounds=target_bounds,
        )

    def actor_loss_fn(actor_params, critic_params, normalizer, batch):
        return actor_loss(
            actor_params, critic_params, normalizer, batch, networks=networks, action_l2=action_l2
        )

    return critic_loss_fn, actor_loss_fn
