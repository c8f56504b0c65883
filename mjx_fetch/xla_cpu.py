"""XLA's CPU fusion emitters make MJX's kinematics ~25x slower; this turns them off.

Measured on the project's 2-core CPU machine (jaxlib 0.10.2, mujoco-mjx
3.3.7): ``mjx.kinematics`` of the Fetch scene takes 23 ms per call with
XLA's (default) MLIR fusion emitters and 0.9 ms without; a vmapped env step
of 8 envs 4.0 s against 22 ms, and the step compiles in 35 s instead of
60 s. The GPU backend is not affected (the flag is read by the CPU backend
only), so setting it costs nothing where a GPU computes.

XLA reads ``XLA_FLAGS`` once, when JAX creates its first backend, and aborts
on a flag it does not know: :func:`configure` therefore adds the flag only

- to a jaxlib whose version it was tested with (``TESTED_JAXLIB``),
- when ``XLA_FLAGS`` does not already name it (the user's choice wins),
- before any JAX backend exists (later it could not act).

``mjx_fetch`` calls it on import (``ddpg_jax`` and the tests' conftest import
``mjx_fetch`` first); ``MJX_FETCH_KEEP_XLA_FLAGS=1`` leaves ``XLA_FLAGS`` alone.
"""

from __future__ import annotations

import importlib.metadata
import os

FLAG_NAME = "xla_cpu_use_fusion_emitters"
FLAG = f"--{FLAG_NAME}=false"
TESTED_JAXLIB = ("0.10.",)  # jaxlib versions known to accept the flag


def _backends_exist() -> bool:
    try:
        from jax._src import xla_bridge
    except ImportError:  # pragma: no cover - a jax without this module
        return False
    return bool(getattr(xla_bridge, "_backends", None))


def configure(environ=os.environ) -> bool:
    """Append FLAG to ``environ["XLA_FLAGS"]`` where it is safe and can act; True if it did."""
    flags = environ.get("XLA_FLAGS", "")
    if environ.get("MJX_FETCH_KEEP_XLA_FLAGS") or FLAG_NAME in flags:
        return False
    try:
        version = importlib.metadata.version("jaxlib")
    except importlib.metadata.PackageNotFoundError:
        return False
    if not version.startswith(TESTED_JAXLIB) or _backends_exist():
        return False
    environ["XLA_FLAGS"] = f"{flags} {FLAG}".strip()
    return True
