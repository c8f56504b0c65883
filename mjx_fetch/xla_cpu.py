"""XLA CPU flags that MJX needs on this project's jaxlib: speed and a hang.

Measured on the project's 2-core CPU machine (jaxlib 0.10.2, mujoco-mjx
3.3.7; benchmarks/RESULTS.md):

- ``--xla_cpu_use_fusion_emitters=false``: with XLA's (default) MLIR fusion
  emitters ``mjx.kinematics`` of the Fetch scene takes 23 ms per call, without
  them 0.9 ms; a vmapped env step of 8 envs 4.0 s against 22 ms, and the step
  compiles in 35 s instead of 60 s.
- ``--xla_cpu_enable_concurrency_optimized_scheduler=false``: with XLA's
  (default) concurrency-optimised scheduler, a jitted reset + step of 256 or
  more envs never returns: every XLA worker thread waits and the caller waits
  on the result (a deadlock; 128 and 192 envs finish). With the scheduler off
  they run.

The GPU backend does not read either flag, so setting them costs nothing
where a GPU computes.

XLA reads ``XLA_FLAGS`` once, when JAX creates its first backend, and aborts
on a flag it does not know: :func:`configure` therefore adds the flags only

- to a jaxlib whose version they were tested with (``TESTED_JAXLIB``),
- each one only when ``XLA_FLAGS`` does not already name it (the user's
  choice wins),
- before any JAX backend exists (later they could not act).

``mjx_fetch`` calls it on import (``ddpg_jax`` and the tests' conftest import
``mjx_fetch`` first); ``MJX_FETCH_KEEP_XLA_FLAGS=1`` leaves ``XLA_FLAGS`` alone.
"""

from __future__ import annotations

import importlib.metadata
import os

FLAGS = {  # name -> value
    "xla_cpu_use_fusion_emitters": "false",  # 25x faster MJX kinematics
    "xla_cpu_enable_concurrency_optimized_scheduler": "false",  # hangs from 256 envs
}
TESTED_JAXLIB = ("0.10.",)  # jaxlib versions known to accept the flags


def _backends_exist() -> bool:
    try:
        from jax._src import xla_bridge
    except ImportError:  # pragma: no cover - a jax without this module
        return False
    return bool(getattr(xla_bridge, "_backends", None))


def configure(environ=os.environ, flags: dict[str, str] = FLAGS) -> list[str]:
    """Append the ``flags`` (name -> value; by default FLAGS) that
    ``environ["XLA_FLAGS"]`` lacks, where safe; the flags added."""
    given = environ.get("XLA_FLAGS", "")
    if environ.get("MJX_FETCH_KEEP_XLA_FLAGS"):
        return []
    try:
        version = importlib.metadata.version("jaxlib")
    except importlib.metadata.PackageNotFoundError:
        return []
    if not version.startswith(TESTED_JAXLIB) or _backends_exist():
        return []
    added = [f"--{name}={value}" for name, value in flags.items() if name not in given]
    if added:
        environ["XLA_FLAGS"] = " ".join([given, *added]).strip()
    return added
