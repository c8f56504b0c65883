"""The DDPG + HER learner: one explicit TrainState and one jitted epoch.

An epoch is a lax.scan over n_cycles cycles; a cycle (baselines order):

1. rollouts_per_cycle rollouts of num_envs envs with the exploring actor;
2. insert their episodes into the HER buffer (unstable/non-finite ones are
   kept out of sampling and counted);
3. update the normaliser from HER-relabelled transitions of these episodes
   (as many as they hold, T per episode);
4. n_batches updates: sample + relabel, critic and actor gradients from the
   same parameters, one Adam step each (a polyak step every
   target_update_every updates, if set);
5. one polyak step of the targets (when target_update_every is None).

Nothing here hides a non-finite loss: epoch metrics carry the mean losses and
a count of updates whose losses were not finite, for the caller to stop on.

Data parallel: given a mesh (parallel.make_mesh), the same epoch runs under
jax.shard_map once per device on its shard of envs and of the buffer, with
replicated parameters; parallel.DeviceAxis holds its cross-device reductions
(gradients, normaliser statistics, metrics). See ddpg_jax/parallel.py.

Several seeds: make_seeds_train_epoch vmaps the same epoch over a stacked
state of independent learners (init_seeds_train_state), one program for all.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any

import jax
import jax.numpy as jnp
import optax
from flax import struct
from jax.sharding import PartitionSpec

from ddpg_jax import her, parallel
from ddpg_jax import normalizer as norm_lib
from ddpg_jax import replay as replay_lib
from ddpg_jax.config import DDPGConfig
from ddpg_jax.exploration import make_explore
from ddpg_jax.losses import make_losses
from ddpg_jax.networks import DDPGNetworks, make_networks
from ddpg_jax.rollout import make_rollout


@struct.dataclass
class TrainState:
    """Everything the learner carries from one epoch to the next (arrays only)."""

    actor_params: Any
    critic_params: Any
    target_actor_params: Any
    target_critic_params: Any
    actor_opt_state: Any
    critic_opt_state: Any
    normalizer: norm_lib.NormalizerState
    replay: replay_lib.ReplayState
    key: jax.Array  # raw uint32 (2,) PRNG key ((S, 2) in a stacked seeds state)
    episodes: jax.Array  # int32 (): env episodes collected (env steps = episodes · T)
    updates: jax.Array  # int32 (): gradient updates done
    cycles: jax.Array  # int32 ()
    epochs: jax.Array  # int32 ()


def env_steps(train_state: TrainState, episode_length: int) -> int:
    """Env steps so far, as a Python int (an int32 counter would overflow past 2^31)."""
    return int(train_state.episodes) * episode_length


def networks_for(env, config: DDPGConfig) -> DDPGNetworks:
    return make_networks(env.observation_size, env.goal_size, env.action_size, config)


def make_optimizer(learning_rate: float, max_grad_norm: float | None):
    adam = optax.adam(learning_rate)
    if max_grad_norm is None:
        return adam
    return optax.chain(optax.clip_by_global_norm(max_grad_norm), adam)


def polyak_update(target, online, polyak: float):
    """target ← polyak · target + (1 − polyak) · online, leaf-wise."""
    return optax.incremental_update(online, target, step_size=1.0 - polyak)


def _raw_key(key: jax.Array) -> jax.Array:
    if jnp.issubdtype(key.dtype, jax.dtypes.prng_key):
        return jax.random.key_data(key)
    return jnp.asarray(key, jnp.uint32)


def init_train_state(
    key: jax.Array, env, config: DDPGConfig, *, num_devices: int = 1
) -> TrainState:
    """Fresh networks (targets equal to them), empty buffer, zero counters.

    ``num_devices``: the buffer's capacity is rounded down to a multiple of it,
    for a state split over that many devices (see :func:`init_sharded_train_state`).
    """
    key = _raw_key(key)
    key, key_init = jax.random.split(key)
    networks = networks_for(env, config)
    actor_params, critic_params = networks.init(key_init)
    spec = replay_lib.EpisodeSpec.from_env(env)
    return TrainState(
        actor_params=actor_params,
        critic_params=critic_params,
        target_actor_params=jax.tree.map(jnp.copy, actor_params),
        target_critic_params=jax.tree.map(jnp.copy, critic_params),
        actor_opt_state=make_optimizer(config.actor_lr, config.max_grad_norm).init(actor_params),
        critic_opt_state=make_optimizer(config.critic_lr, config.max_grad_norm).init(critic_params),
        normalizer=norm_lib.init_normalizer(env.observation_size, env.goal_size),
        replay=replay_lib.init_replay(
            spec, parallel.shard_capacity(config.capacity_episodes(env.episode_length), num_devices)
        ),
        key=key,
        # One array per counter: a donated state must not hold one buffer twice.
        episodes=jnp.zeros((), jnp.int32),
        updates=jnp.zeros((), jnp.int32),
        cycles=jnp.zeros((), jnp.int32),
        epochs=jnp.zeros((), jnp.int32),
    )


def init_sharded_train_state(key: jax.Array, env, config: DDPGConfig, mesh) -> TrainState:
    """:func:`init_train_state`, created in the layout of ``mesh`` (parallel.state_specs)."""
    init = functools.partial(
        init_train_state, env=env, config=config, num_devices=parallel.mesh_size(mesh)
    )
    shardings = parallel.state_shardings(mesh, jax.eval_shape(init, key))
    return jax.jit(init, out_shardings=shardings)(key)


def _mean_metrics(prefix: str, metrics: dict) -> dict:
    return {f"{prefix}/{name}": jnp.mean(value) for name, value in metrics.items()}


def _make_learn(env, config: DDPGConfig, devices: parallel.DeviceAxis) -> Callable:
    """``learn(ts, batch, normalizer) -> (ts, metrics)``: one critic + actor Adam step.

    ``batch`` is this device's part of the update's transitions (all of them
    without a mesh); gradients are averaged over devices before the steps.
    A part drawn from a buffer with no valid episode (her.sample_transitions:
    episode 0's slot, ``valid`` 0) is left out of that mean, and with no valid
    part anywhere the gradients are zero: the learner never fits an empty slot.
    """
    num_steps = env.episode_length
    critic_loss_fn, actor_loss_fn = make_losses(
        networks_for(env, config),
        gamma=config.discount(num_steps),
        clip_target=config.clip_target,
        action_l2=config.action_l2,
        target_bounds=config.target_bounds(num_steps),
    )
    actor_opt = make_optimizer(config.actor_lr, config.max_grad_norm)
    critic_opt = make_optimizer(config.critic_lr, config.max_grad_norm)

    def learn(ts: TrainState, batch: dict, normalizer):
        (c_loss, c_aux), c_grads = jax.value_and_grad(critic_loss_fn, has_aux=True)(
            devices.local(ts.critic_params),
            ts.target_actor_params,
            ts.target_critic_params,
            normalizer,
            batch,
        )
        (a_loss, a_aux), a_grads = jax.value_and_grad(actor_loss_fn, has_aux=True)(
            devices.local(ts.actor_params), ts.critic_params, normalizer, batch
        )
        # The one cross-device step of an update: mean gradients (and losses) over the
        # devices whose part holds valid transitions (every draw is valid or none is).
        has_data = jnp.max(batch["valid"]) > 0
        parts = devices.sum(has_data.astype(jnp.float32))
        (c_grads, a_grads, c_loss, a_loss, c_aux, a_aux) = jax.tree.map(
            lambda x: (devices.sum(jnp.where(has_data, x, 0)) / jnp.maximum(parts, 1)).astype(
                x.dtype
            ),
            (c_grads, a_grads, c_loss, a_loss, c_aux, a_aux),
        )
        c_updates, critic_opt_state = critic_opt.update(
            c_grads, ts.critic_opt_state, ts.critic_params
        )
        a_updates, actor_opt_state = actor_opt.update(a_grads, ts.actor_opt_state, ts.actor_params)
        ts = ts.replace(
            critic_params=optax.apply_updates(ts.critic_params, c_updates),
            actor_params=optax.apply_updates(ts.actor_params, a_updates),
            critic_opt_state=critic_opt_state,
            actor_opt_state=actor_opt_state,
            updates=ts.updates + 1,
        )
        if config.target_update_every is not None:
            ts = _maybe_polyak(ts, ts.updates % config.target_update_every == 0, config.polyak)
        metrics = {
            "loss/critic": c_loss,
            "loss/actor": a_loss,
            "q/data": c_aux["q"],
            "q/target": c_aux["target"],
            "q/policy": a_aux["q_policy"],
            "health/nonfinite_updates": 1.0
            - (jnp.isfinite(c_loss) & jnp.isfinite(a_loss)).astype(jnp.float32),
        }
        return ts, metrics

    return learn


def make_update(env, config: DDPGConfig, *, mesh=None) -> Callable:
    """Jitted ``update(train_state, batch) -> (train_state, metrics)``: one learner step.

    The step of make_train_epoch on a given batch (her.sample_transitions'
    dict of (batch_size, ...) arrays), with ``train_state.normalizer``; the
    state's ``replay`` must be None. With ``mesh`` the batch is split over the
    devices along its first axis (P("data")) and the state replicated: the
    result equals the one-device update on the whole batch (float tolerance).
    """
    devices = parallel.DeviceAxis.of(mesh)
    parallel.check_config(config, devices.size)
    learn = _make_learn(env, config, devices)

    def update(ts: TrainState, batch: dict):
        return learn(ts, batch, ts.normalizer)

    if mesh is None:
        return jax.jit(update)
    replicated, split = PartitionSpec(), PartitionSpec(parallel.AXIS)
    sharded = jax.shard_map(
        update, mesh=mesh, in_specs=(replicated, split), out_specs=(replicated, replicated)
    )
    return jax.jit(sharded)


def make_train_epoch(env, config: DDPGConfig, *, donate: bool = True, mesh=None) -> Callable:
    """Returns the jitted ``train_epoch(train_state) -> (train_state, metrics)``.

    With ``donate`` the input state's buffers are reused for the output: do not
    touch the state passed in after the call. With ``mesh`` (a 1-D
    parallel.make_mesh of D devices) the epoch is data parallel: the state
    must be in parallel.state_specs' layout (init_sharded_train_state) and
    num_envs and batch_size must divide by D (ValueError naming the field);
    ``replay.size`` and ``replay.insert_pos`` then count per shard, while
    buffer/episodes counts all shards.

    Metrics (float32 scalars, replicated on a mesh): rollout/<env metric> and
    rollout/return (means over the epoch's training episodes, at the final
    step), loss/critic, loss/actor, q/data (mean Q(s, a)), q/policy (mean
    Q(s, μ(s))), q/target (mean y), health/nonfinite_updates,
    health/dropped_episodes, buffer/episodes, counters/env_steps,
    counters/updates.
    """
    devices = parallel.DeviceAxis.of(mesh)
    train_epoch = _epoch_fn(env, config, devices)
    donate_argnums = (0,) if donate else ()
    if mesh is None:
        return jax.jit(train_epoch, donate_argnums=donate_argnums)
    return _jit_sharded(train_epoch, env, config, mesh, donate_argnums)


def init_seeds_train_state(keys: jax.Array, env, config: DDPGConfig) -> TrainState:
    """Independent states of :func:`init_train_state`, one per key, stacked on a seed axis.

    ``keys``: (S, 2) raw keys (or S typed keys). Every leaf of the result has
    a leading axis of S; :func:`seed_state` takes one seed's state out.
    """
    return jax.jit(jax.vmap(functools.partial(init_train_state, env=env, config=config)))(keys)


def seed_state(states: TrainState, seed: int) -> TrainState:
    """Seed ``seed``'s TrainState from a stacked one (:func:`init_seeds_train_state`).

    Negative ``seed`` counts from the end; out of range is an IndexError
    (JAX would clamp the index and hand back another seed's learner).
    """
    num_seeds = states.epochs.shape[0]
    if not -num_seeds <= seed < num_seeds:
        raise IndexError(f"seed {seed} out of range for {num_seeds} seeds")
    return jax.tree.map(lambda x: x[seed], states)


def make_seeds_train_epoch(env, config: DDPGConfig, *, donate: bool = True) -> Callable:
    """Jitted ``train_epoch(states) -> (states, metrics)`` for S independent seeds at once.

    The epoch of :func:`make_train_epoch` vmapped over the leading seed axis of
    a stacked state (:func:`init_seeds_train_state`): S learners, each with its
    own networks, buffer and RNG stream, in one program. Seed s computes what
    a single-seed run from the same key computes; XLA rounds the two programs
    differently, and training amplifies that (on PointCarry, parameters 1e-8
    apart after one update, 1e-4 after 40, O(1e-2) after a few hundred), as
    for any two builds of one run (figures measured by hand when this was
    written; the test checks 1e-4 after two PointReach epochs). Meanwhile the
    device runs S·num_envs envs and S batches per update step, which is
    expected to fill a GPU that one seed's kernels leave partly idle (not yet
    measured on a GPU: ``benchmarks/seeds_throughput.py``, NOTES v22).
    Metrics carry the seed axis: each is an (S,) array. One device only.
    """
    train_epoch = _epoch_fn(env, config, parallel.DeviceAxis.of(None))
    return jax.jit(jax.vmap(train_epoch), donate_argnums=(0,) if donate else ())


def _epoch_fn(env, config: DDPGConfig, devices: parallel.DeviceAxis) -> Callable:
    """The un-jitted ``train_epoch(train_state) -> (train_state, metrics)`` of one device."""
    num_steps = env.episode_length
    config.capacity_episodes(num_steps)  # raises if one cycle does not fit the buffer
    parallel.check_config(config, devices.size)
    local_envs = config.num_envs // devices.size
    local_batch = config.batch_size // devices.size
    learn = _make_learn(env, config, devices)
    rollout = make_rollout(env, networks_for(env, config), make_explore(config))
    new_episodes = config.episodes_per_cycle  # over all devices
    local_episodes = new_episodes // devices.size

    def sample(key, episodes, batch_size):
        return her.sample_transitions(
            key,
            episodes,
            batch_size,
            strategy=config.replay_strategy,
            future_p=config.future_p,
            compute_reward=env.compute_reward,
        )

    def collect(ts: TrainState, key):
        """rollouts_per_cycle rollouts of this device's envs -> Episodes (R·N/D, ...), metrics."""

        def one(_, rollout_key):
            result = rollout(ts.actor_params, ts.normalizer, rollout_key, local_envs)
            return None, result

        _, results = jax.lax.scan(one, None, jax.random.split(key, config.rollouts_per_cycle))
        results = jax.tree.map(lambda x: x.reshape((local_episodes,) + x.shape[2:]), results)
        metrics = _mean_metrics("rollout", results.final_metrics)
        metrics["rollout/return"] = jnp.mean(results.episode_return)
        metrics = devices.mean(metrics)  # equal shards: the mean of means is the mean
        dropped = local_episodes - jnp.sum(results.episodes.valid)
        metrics["health/dropped_episodes"] = devices.sum(dropped)
        return results.episodes, metrics

    def update_step(ts: TrainState, key, replay, normalizer):
        return learn(ts, sample(key, replay.episodes, local_batch), normalizer)

    def cycle(ts: TrainState, _):
        key, key_collect, key_norm, key_updates = jax.random.split(ts.key, 4)
        # `key` (carried) stays the same on every device; the others differ per device.
        key_collect, key_norm, key_updates = map(devices.fold, (key_collect, key_norm, key_updates))
        episodes, rollout_metrics = collect(ts, key_collect)
        replay = replay_lib.insert(ts.replay, episodes)
        norm_batch = sample(key_norm, episodes, local_episodes * num_steps)
        normalizer = norm_lib.update_normalizer(
            ts.normalizer,
            norm_batch["observation"],
            norm_batch["goal"],
            clip_obs=config.clip_obs,
            eps=config.norm_eps,
            weights=norm_batch["valid"],
            axis_name=devices.name,  # statistics of all devices' samples
        )
        # The buffer is constant during the updates: closed over, not carried.
        ts = ts.replace(
            replay=None, normalizer=normalizer, key=key, episodes=ts.episodes + new_episodes
        )
        ts, update_metrics = jax.lax.scan(
            functools.partial(update_step, replay=replay, normalizer=normalizer),
            ts,
            jax.random.split(key_updates, config.n_batches),
        )
        if config.target_update_every is None:
            ts = _maybe_polyak(ts, True, config.polyak)
        ts = ts.replace(replay=replay, cycles=ts.cycles + 1)
        metrics = {**rollout_metrics, **{k: jnp.mean(v) for k, v in update_metrics.items()}}
        metrics["health/nonfinite_updates"] = jnp.sum(update_metrics["health/nonfinite_updates"])
        return ts, metrics

    def train_epoch(ts: TrainState):
        ts, per_cycle = jax.lax.scan(cycle, ts, None, length=config.n_cycles)
        metrics = {k: jnp.mean(v) for k, v in per_cycle.items()}
        for name in ("health/nonfinite_updates", "health/dropped_episodes"):
            metrics[name] = jnp.sum(per_cycle[name])
        metrics["buffer/episodes"] = ts.replay.size.astype(jnp.float32) * devices.size
        metrics["counters/env_steps"] = ts.episodes.astype(jnp.float32) * num_steps
        metrics["counters/updates"] = ts.updates.astype(jnp.float32)
        return ts.replace(epochs=ts.epochs + 1), metrics

    return train_epoch


def _jit_sharded(train_epoch: Callable, env, config: DDPGConfig, mesh, donate_argnums):
    """jit(shard_map(train_epoch)): state in parallel.state_specs' layout, metrics replicated."""
    init = functools.partial(
        init_train_state, env=env, config=config, num_devices=parallel.mesh_size(mesh)
    )
    specs = parallel.state_specs(jax.eval_shape(init, jax.ShapeDtypeStruct((2,), jnp.uint32)))
    sharded = jax.shard_map(
        train_epoch, mesh=mesh, in_specs=(specs,), out_specs=(specs, PartitionSpec())
    )
    return jax.jit(sharded, donate_argnums=donate_argnums)


def _maybe_polyak(ts: TrainState, do, polyak: float) -> TrainState:
    def step(target, online):
        return jnp.where(do, polyak_update(target, online, polyak), target)

    return ts.replace(
        target_actor_params=jax.tree.map(step, ts.target_actor_params, ts.actor_params),
        target_critic_params=jax.tree.map(step, ts.target_critic_params, ts.critic_params),
    )


def make_evaluate(
    env, config: DDPGConfig, num_episodes: int | None = None, num_envs: int | None = None
) -> Callable:
    """Returns jitted ``evaluate(actor_params, normalizer, key) -> metrics``.

    Runs ``num_episodes`` (default config.n_test_rollouts) episodes of the
    deterministic policy, ``num_envs`` (default all of them) at a time.
    Metrics: the mean of every env metric at the final step (is_success, ...),
    the mean return, and ``episodes`` (float32). For an env with target bands
    (Fetch: ``target_band``), also ``lift_success``: the success rate over the
    targets that only a lifted block reaches (NaN when the episodes had none),
    the per-epoch sign of the lift that the pick-and-place success mixes with
    pushes.
    """
    num_episodes = config.n_test_rollouts if num_episodes is None else num_episodes
    num_envs = num_episodes if num_envs is None else num_envs
    if num_episodes % num_envs:
        raise ValueError(f"num_envs: {num_envs} does not divide num_episodes {num_episodes}")
    rollout = make_rollout(env, networks_for(env, config), explore=None)
    band_of = getattr(env, "target_band", None)

    def evaluate(actor_params, normalizer, key):
        def chunk(_, chunk_key):
            result = rollout(actor_params, normalizer, chunk_key, num_envs)
            # Which episodes' targets only a lift reaches (None, no output, without bands).
            lift = band_of(result.episodes.desired_goal[:, 0]) == env.LIFT_BAND if band_of else None
            return None, (result.final_metrics, result.episode_return, lift)

        _, (final_metrics, returns, lift) = jax.lax.scan(
            chunk, None, jax.random.split(key, num_episodes // num_envs)
        )
        metrics = {name: jnp.mean(value) for name, value in final_metrics.items()}
        metrics["return"] = jnp.mean(returns)
        metrics["episodes"] = jnp.float32(num_episodes)
        if band_of:
            lifted = jnp.sum(jnp.where(lift, final_metrics["is_success"], 0.0))
            count = jnp.sum(lift)
            metrics["lift_success"] = jnp.where(count > 0, lifted / jnp.maximum(count, 1), jnp.nan)
        return metrics

    return jax.jit(evaluate)
