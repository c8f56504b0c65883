"""Fetch pick-and-place (Gymnasium-Robotics semantics) with a moving obstacle, in MuJoCo MJX."""

import contextlib
import io
import os

from mjx_fetch import xla_cpu

xla_cpu.configure()  # before any JAX backend exists; see mjx_fetch/xla_cpu.py

# mujoco.mjx prints "Failed to import warp" on stdout when its optional Warp
# backend is absent. Every entry point imports this package first (ddpg_jax
# does, before brax), so importing mjx once here, quietly, keeps the stdout of
# train.py, eval.py and the benchmark scripts (JSON) clean.
try:
    with contextlib.redirect_stdout(io.StringIO()):
        import mujoco.mjx  # noqa: E402, F401
except (AttributeError, ImportError, OSError, RuntimeError) as e:
    # mujoco starts the OpenGL backend MUJOCO_GL names at import; a missing
    # library shows as PyOpenGL's "'NoneType' object has no attribute ...".
    if not os.environ.get("MUJOCO_GL"):
        raise
    raise ImportError(
        f"MUJOCO_GL={os.environ['MUJOCO_GL']}: mujoco could not start that OpenGL backend "
        f"({type(e).__name__}: {e}); install its library, or unset MUJOCO_GL (only "
        "eval.py --video renders, and it picks EGL or OSMesa itself)"
    ) from e

from mjx_fetch.config import EnvConfig  # noqa: E402
from mjx_fetch.env import FetchPickAndPlace, State  # noqa: E402
from mjx_fetch.expert import expert_action  # noqa: E402
from mjx_fetch.rewards import compute_reward  # noqa: E402

__all__ = ["EnvConfig", "FetchPickAndPlace", "State", "compute_reward", "expert_action"]
