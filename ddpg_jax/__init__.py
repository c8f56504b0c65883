"""DDPG + HER on device, in JAX: pure functions and one explicit TrainState."""

import mjx_fetch  # noqa: F401  (first: its import sets XLA's CPU flags, mjx_fetch/xla_cpu.py)
from ddpg_jax.config import DDPGConfig, default_config, paper_config, preset
from ddpg_jax.training import (
    TrainState,
    env_steps,
    init_train_state,
    make_evaluate,
    make_train_epoch,
)

__all__ = [
    "DDPGConfig",
    "TrainState",
    "default_config",
    "env_steps",
    "init_train_state",
    "make_evaluate",
    "make_train_epoch",
    "paper_config",
    "preset",
]
