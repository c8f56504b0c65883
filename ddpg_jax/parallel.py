"""Data parallelism over the devices of a 1-D mesh, with ``jax.shard_map``.

With a mesh of D devices (axis ``"data"``), ``training.make_train_epoch``
runs the epoch once per device on that device's shard:

* its num_envs / D envs (its own rollouts, its RNG stream: the cycle keys
  folded with the device index);
* its shard of the HER buffer: D rings of capacity / D episodes each, which
  advance in lockstep (every device inserts the same number of episodes per
  cycle), so ``replay.insert_pos`` and ``replay.size`` are per-shard values
  and the same on every device;
* batch_size / D transitions per update, sampled from its shard.

Everything else (parameters, targets, optimiser states, normaliser, key,
counters) is replicated: the devices average their gradients before every
Adam step (the mean of per-device mean losses over equal shards is the
full-batch mean loss), combine their normaliser statistics (brax's Welford
update over the axis) and average their metrics, so they all apply the same
update and the replicas never drift apart. :class:`DeviceAxis` is the one
place where these reductions happen; without a mesh its methods do nothing,
and the epoch is the single-device program.

Multi-host: call ``jax.distributed.initialize()`` first in every process and
build the mesh over ``jax.devices()`` (all hosts' devices); the same program
then runs SPMD over the hosts (XLA's collectives, no other transport).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import jax
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

AXIS = "data"


def make_mesh(devices: Sequence[jax.Device] | None = None) -> Mesh:
    """A 1-D mesh named ``AXIS`` over ``devices`` (default: all local devices)."""
    devices = jax.local_devices() if devices is None else list(devices)
    if not devices:
        raise ValueError("devices: a mesh needs at least one device")
    return Mesh(np.asarray(devices), (AXIS,))


def mesh_size(mesh: Mesh | None) -> int:
    return 1 if mesh is None else int(mesh.devices.size)


def per_device(total: int, num_devices: int, field: str) -> int:
    """``total / num_devices``; ValueError naming the DDPGConfig field if it does not divide."""
    if total % num_devices:
        raise ValueError(
            f"DDPGConfig.{field} {total} is not divisible by the {num_devices} devices it is "
            "spread over: choose a multiple of the device count, or fewer devices"
        )
    return total // num_devices


def check_config(config, num_devices: int) -> None:
    """Raises ValueError (naming the field) unless num_envs and batch_size split evenly."""
    per_device(config.num_envs, num_devices, "num_envs")
    per_device(config.batch_size, num_devices, "batch_size")


def shard_capacity(capacity: int, num_devices: int) -> int:
    """The buffer capacity (episodes) rounded down to a multiple of the device count."""
    return capacity // num_devices * num_devices


def vary_like(tree, reference: jax.Array):
    """``tree`` typed as varying over every mesh axis ``reference`` varies over.

    Inside shard_map a scan's carry must keep its type; an env state whose
    constant fields (a zero reward, say) are replicated at reset but become
    per-device after a step needs this on its initial value. Outside
    shard_map it returns ``tree`` unchanged.
    """
    axes = _varying_axes(reference)

    def leaf(x):
        missing = tuple(sorted(axes - _varying_axes(x)))
        return jax.lax.pcast(x, missing, to="varying") if missing else x

    return jax.tree.map(leaf, tree) if axes else tree


def _varying_axes(x) -> frozenset:
    """The mesh axes ``x`` varies over inside shard_map (empty outside)."""
    aval = jax.typeof(x)
    mat = getattr(aval, "manual_axis_type", None)  # jax >= 0.10
    if mat is not None:
        return frozenset(mat.varying)
    return frozenset(getattr(aval, "vma", ()))  # earlier jax


def _is_spec(x) -> bool:
    return isinstance(x, PartitionSpec)


def state_specs(train_state):
    """PartitionSpecs of a TrainState (or its shapes): buffer episodes split, rest replicated."""
    replicated = jax.tree.map(lambda _: PartitionSpec(), train_state)
    episodes = jax.tree.map(lambda _: PartitionSpec(AXIS), train_state.replay.episodes)
    return replicated.replace(replay=replicated.replay.replace(episodes=episodes))


def state_shardings(mesh: Mesh, train_state):
    """NamedShardings of a TrainState on ``mesh`` (for jit out_shardings, device_put, restore)."""
    return jax.tree.map(
        lambda spec: NamedSharding(mesh, spec), state_specs(train_state), is_leaf=_is_spec
    )


def with_shardings(shapes, shardings):
    """ShapeDtypeStructs carrying ``shardings`` (a restore template that lands sharded)."""
    return jax.tree.map(
        lambda s, sharding: jax.ShapeDtypeStruct(s.shape, s.dtype, sharding=sharding),
        shapes,
        shardings,
    )


@dataclasses.dataclass(frozen=True)
class DeviceAxis:
    """The cross-device operations of the epoch body, over mesh axis ``name``.

    ``name=None`` (no mesh): every method is the identity, so the body is the
    single-device program unchanged.
    """

    name: str | None = None
    size: int = 1

    @classmethod
    def of(cls, mesh: Mesh | None) -> DeviceAxis:
        return cls() if mesh is None else cls(AXIS, mesh_size(mesh))

    def mean(self, tree):
        """The mean over devices (gradients, metrics): replicated afterwards."""
        return tree if self.name is None else jax.lax.pmean(tree, self.name)

    def sum(self, tree):
        """The sum over devices (counts)."""
        return tree if self.name is None else jax.lax.psum(tree, self.name)

    def local(self, tree):
        """Marks replicated values as per-device before differentiating them.

        Inside shard_map, the gradient with respect to a replicated value is
        summed over devices implicitly; taken with respect to its per-device
        copy it stays per-device, and :meth:`mean` averages it explicitly.
        """
        return tree if self.name is None else jax.lax.pcast(tree, self.name, to="varying")

    def fold(self, key: jax.Array) -> jax.Array:
        """This device's RNG stream (unchanged on one device, to match the plain program)."""
        if self.size == 1:
            return key
        return jax.random.fold_in(key, jax.lax.axis_index(self.name))
