"""Fetch pick-and-place (Gymnasium-Robotics semantics) with a moving obstacle, in MuJoCo MJX."""

from mjx_fetch import xla_cpu

xla_cpu.configure()  # before any JAX backend exists; see mjx_fetch/xla_cpu.py

from mjx_fetch.config import EnvConfig  # noqa: E402
from mjx_fetch.env import FetchPickAndPlace, State  # noqa: E402
from mjx_fetch.expert import expert_action  # noqa: E402
from mjx_fetch.rewards import compute_reward  # noqa: E402

__all__ = ["EnvConfig", "FetchPickAndPlace", "State", "compute_reward", "expert_action"]
