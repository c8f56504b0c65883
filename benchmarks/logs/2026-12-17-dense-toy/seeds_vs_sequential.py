"""Three PointCarry seeds one after the other against side by side (one process).

PYTHONPATH=. .venv/bin/python benchmarks/logs/2026-12-17-dense-toy/seeds_vs_sequential.py
"""

import dataclasses
import time

import jax
import jax.numpy as jnp

from benchmarks.dense_toy import BASE, BOUNDS
from ddpg_jax.point_env import PointCarry
from ddpg_jax.training import (
    init_seeds_train_state,
    init_train_state,
    make_seeds_train_epoch,
    make_train_epoch,
)

env = PointCarry("dense")
config = dataclasses.replace(BASE, **BOUNDS["dense"])
keys = [jax.random.PRNGKey(s) for s in range(3)]
REPEATS = 5

epoch = make_train_epoch(env, config)
states = [init_train_state(k, env, config) for k in keys]
states = [epoch(s)[0] for s in states]  # compile, and fill the buffers a little
jax.block_until_ready(states)
t = time.perf_counter()
for _ in range(REPEATS):
    states = [epoch(s)[0] for s in states]
jax.block_until_ready(states)
sequential = (time.perf_counter() - t) / REPEATS

seeds_epoch = make_seeds_train_epoch(env, config)
stacked = seeds_epoch(init_seeds_train_state(jnp.stack(keys), env, config))[0]
jax.block_until_ready(stacked)
t = time.perf_counter()
for _ in range(REPEATS):
    stacked = seeds_epoch(stacked)[0]
jax.block_until_ready(stacked)
together = (time.perf_counter() - t) / REPEATS

print(f"device {jax.devices()[0].device_kind}: seconds per epoch of three seeds")
print(
    f"one after the other {sequential:.3f}, side by side {together:.3f}, "
    f"speed-up {sequential / together:.2f}x"
)
