"""DDPG + HER on device, in JAX: pure functions and one explicit TrainState."""

from mjx_fetch import xla_cpu

xla_cpu.configure()  # before any JAX backend exists; see mjx_fetch/xla_cpu.py

from ddpg_jax.config import DDPGConfig, default_config, paper_config, preset  # noqa: E402
from ddpg_jax.training import (  # noqa: E402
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
