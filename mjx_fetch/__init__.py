"""Fetch pick-and-place (Gymnasium-Robotics semantics) with a moving obstacle, in MuJoCo MJX."""

from mjx_fetch.config import EnvConfig
from mjx_fetch.env import FetchPickAndPlace, State
from mjx_fetch.expert import expert_action
from mjx_fetch.rewards import compute_reward

__all__ = ["EnvConfig", "FetchPickAndPlace", "State", "compute_reward", "expert_action"]
