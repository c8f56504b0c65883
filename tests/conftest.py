"""Shared fixtures. MJX compiles slowly on CPU (~30 s a function), so every
jitted env function is built once per session, for one batch size, and all
tests reuse it."""

from __future__ import annotations

import functools
import os

import jax
import pytest

import mjx_fetch  # noqa: F401  (its import sets XLA's CPU flags before any backend starts)
from mjx_fetch import xla_cpu

# The suite compiles far more than it runs: with LLVM at -O0 XLA compiles MJX's
# programs about a third faster (the vmapped S2 step 39 s -> 26 s on 2 cores)
# and the suite takes ~25% less time. Added by the same rules as the CPU flags
# (a level given in XLA_FLAGS wins; no backend exists yet). Programs that
# differ only in how they are partitioned may then round differently
# (test_ddpg_parallel.py).
xla_cpu.configure(flags={"xla_backend_optimization_level": "0"})

os.environ.setdefault("MUJOCO_GL", "disable")
# Reuses compiled executables across sessions on the same machine.
jax.config.update(
    "jax_compilation_cache_dir", os.path.join(os.path.dirname(__file__), "..", ".jax_cache")
)
jax.config.update("jax_persistent_cache_min_compile_time_secs", 5.0)

BATCH = 2  # every batched env test uses this many envs


class Jitted:
    """An env with its vmapped reset/reset_to/step compiled once for BATCH envs."""

    def __init__(self, env):
        self.env = env
        self.reset = jax.jit(jax.vmap(env.reset))
        self.reset_to = jax.jit(jax.vmap(env.reset_to))
        self.step = jax.jit(jax.vmap(env.step))

    def keys(self, seed: int):
        return jax.random.split(jax.random.PRNGKey(seed), BATCH)


@functools.cache
def _jitted(scenario: str) -> Jitted:
    from mjx_fetch import EnvConfig, FetchPickAndPlace

    return Jitted(FetchPickAndPlace(EnvConfig(scenario=scenario)))


@pytest.fixture(scope="session")
def s1():
    return _jitted("s1")


@pytest.fixture(scope="session")
def s2():
    return _jitted("s2")


# The files that compile the most, in the order they should start: with two
# workers and whole groups of files per worker (--dist loadgroup, one group
# per file unless SAME_WORKER says otherwise), starting them first keeps one
# long file from running alone at the end.
SLOWEST_FIRST = ("test_env.py", "test_train_cli.py", "test_eval_video.py", "test_ddpg_parallel.py")
# Files that share a worker with another file, to reuse its compiled fixtures:
# the parity replay steps the same s1 functions as test_env.py (~90 s of compile).
SAME_WORKER = {"test_parity.py": "test_env.py"}


def pytest_collection_modifyitems(config, items):
    def group(item):
        return SAME_WORKER.get(item.path.name, item.path.name)

    def rank(item):
        name = group(item)
        return SLOWEST_FIRST.index(name) if name in SLOWEST_FIRST else len(SLOWEST_FIRST)

    for item in items:
        item.add_marker(pytest.mark.xdist_group(group(item)))
    items.sort(key=rank)  # stable: each file keeps its own order
