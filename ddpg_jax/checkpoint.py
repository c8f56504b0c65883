"""TrainState checkpoints with orbax: one step per epoch, atomic, the last few kept.

A checkpoint holds up to three items:

* ``state``: the TrainState without its replay buffer (params, target params,
  optimiser states, normaliser, RNG key, counters);
* ``replay``: the HER buffer, only when saved with ``save_buffer`` (it can be
  gigabytes; without it a resumed run starts with an empty buffer);
* ``meta``: a JSON dict of the caller's (epoch, env steps, wall time, ...).

Saves are synchronous: the state passed in may be donated to the next jitted
epoch as soon as :meth:`Checkpointer.save` returns. Orbax writes each step to a
temporary directory and renames it when complete, so an interrupted save
leaves the previous checkpoints intact.
"""

from __future__ import annotations

import contextlib
import logging
from collections.abc import Callable
from pathlib import Path

import jax
import orbax.checkpoint as ocp

from ddpg_jax.replay import ReplayState
from ddpg_jax.training import TrainState


def abstract_like(tree):
    """ShapeDtypeStructs (with sharding) of a tree of arrays or ShapeDtypeStructs."""
    device = jax.devices()[0]

    def leaf(x):
        sharding = getattr(x, "sharding", None) or jax.sharding.SingleDeviceSharding(device)
        return jax.ShapeDtypeStruct(x.shape, x.dtype, sharding=sharding)

    return jax.tree.map(leaf, tree)


class Checkpointer:
    """Epoch-numbered checkpoints of a TrainState under ``directory``."""

    def __init__(self, directory: str | Path, *, max_to_keep: int = 3):
        self.directory = Path(directory).absolute()
        options = ocp.CheckpointManagerOptions(
            max_to_keep=max_to_keep, enable_async_checkpointing=False, create=True
        )
        self._manager = ocp.CheckpointManager(self.directory, options=options)

    def latest_epoch(self) -> int | None:
        return self._manager.latest_step()

    def epochs(self) -> list[int]:
        return list(self._manager.all_steps())

    def save(self, epoch: int, train_state: TrainState, meta: dict, *, save_buffer: bool) -> None:
        items = {
            "state": ocp.args.StandardSave(train_state.replace(replay=None)),
            "meta": ocp.args.JsonSave({**meta, "has_buffer": save_buffer}),
        }
        if save_buffer:
            items["replay"] = ocp.args.StandardSave(train_state.replay)
        self._manager.save(epoch, args=ocp.args.Composite(**items), force=True)
        self._manager.wait_until_finished()

    def read_meta(self, epoch: int | None = None) -> dict:
        epoch = self.latest_epoch() if epoch is None else epoch
        if epoch is None:
            raise FileNotFoundError(f"no checkpoint in {self.directory}")
        args = ocp.args.Composite(meta=ocp.args.JsonRestore())
        return self._manager.restore(epoch, args=args)["meta"]

    def restore(
        self,
        template: TrainState,
        epoch: int | None = None,
        *,
        fresh_replay: Callable[[], ReplayState] | None = None,
    ) -> tuple[TrainState, dict]:
        """Restores onto ``template`` (arrays or ShapeDtypeStructs of the expected shapes).

        Returns (train_state, meta). A checkpoint saved without its buffer gets
        ``fresh_replay()`` (an empty buffer) instead, and so does one saved with
        it whose ``replay`` item is gone (a run copied without its gigabytes):
        then ``meta["has_buffer"]`` is False and ``meta["buffer_missing"]`` True.
        """
        epoch = self.latest_epoch() if epoch is None else epoch
        meta = self.read_meta(epoch)
        if meta.get("has_buffer") and not (self.directory / str(epoch) / "replay").is_dir():
            meta = {**meta, "has_buffer": False, "buffer_missing": True}
        if not meta.get("has_buffer") and fresh_replay is None:
            raise ValueError(f"checkpoint {epoch} has no replay buffer: pass fresh_replay")
        items = {"state": ocp.args.StandardRestore(abstract_like(template.replace(replay=None)))}
        if meta.get("has_buffer"):
            items["replay"] = ocp.args.StandardRestore(abstract_like(template.replay))
        restored = self._manager.restore(epoch, args=ocp.args.Composite(**items))
        replay = restored["replay"] if meta.get("has_buffer") else fresh_replay()
        return restored["state"].replace(replay=replay), meta

    def close(self) -> None:
        self._manager.close()

    def __enter__(self) -> Checkpointer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


@contextlib.contextmanager
def _read_only_manager(directory: Path):
    """An orbax manager that writes nothing under ``directory`` (no create, no cleanup)."""
    if not directory.is_dir():
        raise FileNotFoundError(f"no checkpoint directory {directory}")
    options = ocp.CheckpointManagerOptions(
        read_only=True, create=False, max_to_keep=None, save_interval_steps=0
    )
    absl_logger = logging.getLogger("absl")
    level = absl_logger.level
    absl_logger.setLevel(logging.ERROR)  # "Given directory is read only": as asked
    try:
        manager = ocp.CheckpointManager(directory, options=options)
    finally:
        absl_logger.setLevel(level)
    try:
        yield manager
    finally:
        manager.close()


def kept_epochs_read_only(directory: str | Path) -> list[int]:
    """The kept checkpoints' epochs, oldest first; FileNotFoundError when there is none."""
    directory = Path(directory).absolute()
    with _read_only_manager(directory) as manager:
        return _kept(manager, directory)


def _kept(manager, directory: Path) -> list[int]:
    kept = sorted(int(step) for step in manager.all_steps())
    if not kept:
        raise FileNotFoundError(f"no checkpoint in {directory}")
    return kept


def check_kept(directory: str | Path, epoch: int | None, kept: list[int]) -> int:
    """``epoch`` (the newest when None) after checking it is one of ``kept``; LookupError if not."""
    epoch = kept[-1] if epoch is None else epoch
    if epoch not in kept:
        raise LookupError(
            f"no checkpoint of epoch {epoch} in {Path(directory).absolute()}; kept: {kept}"
        )
    return epoch


def restore_state_read_only(
    directory: str | Path, template: TrainState, epoch: int | None = None
) -> tuple[TrainState, dict, int]:
    """(state without replay, meta, epoch) of a checkpoint, opened read-only.

    For evaluation: writes nothing under ``directory`` (no ``create``, no
    cleanup of old steps) and never reads the replay buffer. ``template``'s
    replay is ignored. Raises FileNotFoundError when there is no checkpoint,
    LookupError when ``epoch`` is not one of those kept.
    """
    directory = Path(directory).absolute()
    with _read_only_manager(directory) as manager:
        epoch = check_kept(directory, epoch, _kept(manager, directory))
        items = {
            "state": ocp.args.StandardRestore(abstract_like(template.replace(replay=None))),
            "meta": ocp.args.JsonRestore(),
        }
        restored = manager.restore(epoch, args=ocp.args.Composite(**items))
    return restored["state"], dict(restored["meta"]), int(epoch)
