"""Running mean/std of observations and goals, as pure state (baselines practice).

Built on ``brax.training.acme.running_statistics`` (batched Welford updates)
over the nest ``{"observation": (obs,), "goal": (goal,)}``. As in baselines:
inputs are clipped to ±clip_obs before the statistics see them and before
normalising, std is floored at ``eps`` (``sqrt(max(eps², var))``), and the
normalised values are clipped to ±norm_clip.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from brax.training.acme import running_statistics

NormalizerState = running_statistics.RunningStatisticsState


def init_normalizer(observation_size: int, goal_size: int) -> NormalizerState:
    """Mean 0, std 1, count 0."""
    state = running_statistics.init_state(
        {
            "observation": jnp.zeros((observation_size,), jnp.float32),
            "goal": jnp.zeros((goal_size,), jnp.float32),
        }
    )
    # A strong-typed array rather than the Python float brax leaves here, so that
    # a state restored from a checkpoint has the same abstract type (no retrace).
    return state.replace(std_eps=jnp.zeros((), jnp.float32))


def update_normalizer(
    state: NormalizerState,
    observation: jax.Array,
    goal: jax.Array,
    *,
    clip_obs: float,
    eps: float,
    weights: jax.Array | None = None,
    axis_name: str | None = None,
) -> NormalizerState:
    """Adds a batch: observation (B, obs), goal (B, goal), weights (B,) or None.

    Rows of weight 0 are ignored whatever they hold (a NaN there would
    otherwise poison the sums, 0 · NaN being NaN); a batch of total weight 0
    leaves the state unchanged. ``axis_name``: a mapped axis (shard_map) over
    which each device holds part of the batch; the statistics then combine
    all parts, as one batch would.
    """
    batch = {
        "observation": jnp.clip(observation, -clip_obs, clip_obs),
        "goal": jnp.clip(goal, -clip_obs, clip_obs),
    }
    if weights is not None:
        keep = weights[:, None] > 0
        batch = {k: jnp.where(keep, v, 0.0) for k, v in batch.items()}
    new_state = running_statistics.update(
        state, batch, weights=weights, std_min_value=eps, pmap_axis_name=axis_name
    )
    if weights is None:
        return new_state
    total = jnp.sum(weights)
    has_data = (total if axis_name is None else jax.lax.psum(total, axis_name)) > 0
    return jax.tree.map(lambda new, old: jnp.where(has_data, new, old), new_state, state)


def normalize(
    state: NormalizerState,
    observation: jax.Array,
    goal: jax.Array,
    *,
    clip_obs: float,
    norm_clip: float,
) -> jax.Array:
    """(..., obs), (..., goal) -> (..., obs + goal) network input."""
    batch = {
        "observation": jnp.clip(observation, -clip_obs, clip_obs),
        "goal": jnp.clip(goal, -clip_obs, clip_obs),
    }
    normalized = running_statistics.normalize(batch, state, max_abs_value=norm_clip)
    return jnp.concatenate([normalized["observation"], normalized["goal"]], axis=-1)
