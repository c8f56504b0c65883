"""DDPG + HER on device, in JAX: pure functions and one explicit TrainState."""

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
