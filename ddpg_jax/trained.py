"""A run directory read back: the spec each checkpoint trained with, and its policy.

eval.py, the video writer, the reference-env evaluation and the benchmarks
load a run through :func:`load_policy`: config.json's spec, the env rebuilt
as it was at the checkpoint's epoch (:func:`spec_trained_at` undoes the
curriculum stages and resume changes recorded after it), and the actor and
normaliser restored read-only. Nothing here writes to the run directory.
"""

from __future__ import annotations

import dataclasses
import functools
from pathlib import Path
from typing import Any

import jax

from ddpg_jax.run import check_stored_sizes, checkpoint_epoch, missing_checkpoint, read_run_config
from ddpg_jax.spec import DDPG_FIELDS, RunError, RunSpec, make_env, spec_from_config
from ddpg_jax.training import init_train_state


@dataclasses.dataclass(frozen=True)
class PolicyCheckpoint:
    """What evaluating a run needs: its spec, the env, and the policy of one kept
    checkpoint (the last unless load_policy is given an epoch)."""

    run_dir: Path
    spec: RunSpec
    env: Any
    actor_params: Any
    normalizer: Any
    epoch: int
    meta: dict
    critic_params: Any = None  # for diagnostics of the critic (benchmarks/critic_fit.py)

    def with_env_config(self, **overrides) -> PolicyCheckpoint:
        """The same policy on its env with these EnvConfig fields replaced.

        The env's own checks apply (ValueError for a bad value). For settings
        that keep the observation layout (physics, spawn): the benchmarks
        that ask how a trained policy fares on another env.
        """
        spec = dataclasses.replace(self.spec, env_config={**self.spec.env_config, **overrides})
        return dataclasses.replace(self, spec=spec, env=make_env(spec))


def spec_trained_at(stored_config: dict, spec: RunSpec, epoch: int) -> RunSpec:
    """The spec that trained a run's checkpoint of ``epoch``: ``spec`` (config.json's,
    the values in force now) with every change recorded after that epoch undone.

    config.json records each change with its old and new values: curriculum
    stages under ``stages`` (``after_epoch``), resumes under ``resumes``
    (``from_epoch``). A change after epoch B applies from epoch B + 1, so a
    checkpoint of epoch <= B predates it; the earliest such change holds the
    value it was trained with.
    """
    records = [(s["after_epoch"], s["changed"]) for s in stored_config.get("stages", ())]
    records += [
        (r["from_epoch"], r["changed"])
        for r in stored_config.get("resumes", ())
        if r.get("changed")
    ]
    trained = {}
    for boundary, changed in sorted(records, key=lambda record: -record[0]):
        if boundary >= epoch:
            trained.update({name: old for name, (old, _new) in changed.items()})
    if not trained:
        return spec
    ddpg = {k: v for k, v in trained.items() if k in DDPG_FIELDS}
    env_config = {k: v for k, v in trained.items() if k not in DDPG_FIELDS}
    return dataclasses.replace(
        spec,
        env_config={**spec.env_config, **env_config},
        ddpg=dataclasses.replace(spec.ddpg, **ddpg),
    )


def read_run_spec(run_dir: Path) -> tuple[dict, RunSpec]:
    """(config.json's dict, its RunSpec) of a run; RunError (one line) when there is none."""
    if not run_dir.is_dir():
        raise RunError(f"{run_dir}: no such run directory")
    path = run_dir / "config.json"
    if not path.is_file():
        raise RunError(f"{run_dir} holds no run (no config.json)")
    stored = read_run_config(run_dir)
    return stored, spec_from_config(stored, path)


def checkpoint_spec(run_dir: str | Path, epoch: int | None = None) -> tuple[dict, RunSpec, int]:
    """(config.json's dict, the spec that trained the checkpoint, its epoch) of a run.

    The checkpoint is ``epoch``'s (one of those kept) or the newest. Read from
    config.json and the checkpoint index alone: no env is built, nothing is
    restored. RunError (one line) for a missing run or checkpoint, or an epoch
    not kept.
    """
    run_dir = Path(run_dir)
    stored, spec = read_run_spec(run_dir)
    epoch = checkpoint_epoch(run_dir, epoch)
    return stored, spec_trained_at(stored, spec, epoch), epoch


def load_policy(run_dir: str | Path, epoch: int | None = None) -> PolicyCheckpoint:
    """Reads config.json, rebuilds the env and restores the actor + normaliser (read-only).

    The env is the one the checkpoint trained on (checkpoint_spec): for a
    checkpoint from before a curriculum stage or a resume's change, the
    values in force then.

    ``epoch``: that checkpoint (one of those kept) instead of the newest.
    Raises RunError (one line) for a missing run, a missing or unreadable
    checkpoint, an epoch not kept, or a checkpoint that does not fit the env
    rebuilt from config.json.
    """
    from ddpg_jax.checkpoint import restore_state_read_only

    run_dir = Path(run_dir)
    stored, spec, epoch = checkpoint_spec(run_dir, epoch)
    env = make_env(spec)
    check_stored_sizes(stored, env, run_dir)
    init = functools.partial(init_train_state, env=env, config=spec.ddpg)
    shapes = jax.eval_shape(init, jax.random.PRNGKey(0))
    checkpoints = run_dir / "checkpoints"
    try:
        state, meta, epoch = restore_state_read_only(checkpoints, shapes, epoch)
    except FileNotFoundError:
        raise missing_checkpoint(run_dir) from None
    except Exception as e:  # orbax reports corrupt files and mismatched trees in many ways
        text = str(e).strip()
        first = text.splitlines()[0] if text else type(e).__name__
        raise RunError(f"cannot restore the checkpoint in {checkpoints}: {first}") from None
    return PolicyCheckpoint(
        run_dir=run_dir,
        spec=spec,
        env=env,
        actor_params=state.actor_params,
        normalizer=state.normalizer,
        epoch=epoch,
        meta=meta,
        critic_params=state.critic_params,
    )
