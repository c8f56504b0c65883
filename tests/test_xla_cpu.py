"""mjx_fetch.xla_cpu: when the CPU flags are added to XLA_FLAGS, and when not."""

from __future__ import annotations

import math
import os
import subprocess
import sys
import textwrap

import pytest

from mjx_fetch import xla_cpu

ALL = [f"--{name}={value}" for name, value in xla_cpu.FLAGS.items()]


@pytest.fixture
def fresh(monkeypatch):
    """configure() as on a fresh process: a tested jaxlib, no JAX backend yet."""
    monkeypatch.setattr(xla_cpu, "_backends_exist", lambda: False)
    monkeypatch.setattr(xla_cpu.importlib.metadata, "version", lambda name: "0.10.2")


def test_the_test_process_runs_with_the_flags():
    # conftest imports mjx_fetch before any backend starts, on the pinned jaxlib.
    flags = os.environ.get("XLA_FLAGS", "").split()
    assert "--xla_cpu_use_fusion_emitters=false" in flags
    assert "--xla_cpu_enable_concurrency_optimized_scheduler=false" in flags
    assert "--xla_backend_optimization_level=0" in flags  # the suite's own (conftest)


def test_flags_are_appended_to_the_users_flags(fresh):
    environ = {"XLA_FLAGS": "--xla_force_host_platform_device_count=2"}
    assert xla_cpu.configure(environ) == ALL
    assert environ["XLA_FLAGS"] == " ".join(["--xla_force_host_platform_device_count=2", *ALL])
    empty = {}
    assert xla_cpu.configure(empty) == ALL and empty["XLA_FLAGS"] == " ".join(ALL)
    assert xla_cpu.configure(empty) == [] and empty["XLA_FLAGS"] == " ".join(ALL)  # once


def test_a_flag_the_user_set_is_left_as_set(fresh):
    environ = {"XLA_FLAGS": "--xla_cpu_use_fusion_emitters=true"}
    assert xla_cpu.configure(environ) == ["--xla_cpu_enable_concurrency_optimized_scheduler=false"]
    assert environ["XLA_FLAGS"].split() == [
        "--xla_cpu_use_fusion_emitters=true",
        "--xla_cpu_enable_concurrency_optimized_scheduler=false",
    ]


def test_keep_flags_leaves_xla_flags_alone(fresh):
    environ = {"MJX_FETCH_KEEP_XLA_FLAGS": "1"}
    assert xla_cpu.configure(environ) == [] and environ == {"MJX_FETCH_KEEP_XLA_FLAGS": "1"}


def test_untested_jaxlib_or_a_started_backend_is_left_alone(fresh, monkeypatch):
    environ = {}
    monkeypatch.setattr(xla_cpu.importlib.metadata, "version", lambda name: "0.12.0")
    assert xla_cpu.configure(environ) == [] and environ == {}  # it might abort on the flags
    monkeypatch.setattr(xla_cpu.importlib.metadata, "version", lambda name: "0.10.2")
    monkeypatch.setattr(xla_cpu, "_backends_exist", lambda: True)
    assert xla_cpu.configure(environ) == [] and environ == {}  # too late to act


def test_256_envs_reset_and_step_in_one_program_finish():
    """With XLA's concurrency-optimised CPU scheduler this program never returned.

    A fresh process (the flags act only before the backend starts), with a
    timeout: a regression is a failure, not a hung suite.
    """
    code = textwrap.dedent(
        """
        import jax, jax.numpy as jnp
        from mjx_fetch import EnvConfig, FetchPickAndPlace
        env = FetchPickAndPlace(EnvConfig(scenario="s1"))
        n = 256
        def f(key):
            s = jax.vmap(env.reset)(jax.random.split(key, n))
            return jax.vmap(env.step)(s, jnp.zeros((n, env.action_size))).obs["observation"]
        print(float(jax.jit(f)(jax.random.PRNGKey(0)).sum()))
        """
    )
    # LLVM at -O0, as the rest of the suite (conftest.py): the compile takes 52 s
    # instead of 85 s on 2 cores, and without configure's flags the program
    # still hangs (checked: no result in 180 s, MJX_FETCH_KEEP_XLA_FLAGS=1).
    environ = {
        **{k: v for k, v in os.environ.items() if k != "XLA_FLAGS"},
        "XLA_FLAGS": "--xla_backend_optimization_level=0",
    }
    try:
        out = subprocess.run(
            [sys.executable, "-c", code],
            env=environ,
            capture_output=True,
            text=True,
            timeout=300,
        )
    except subprocess.TimeoutExpired:
        pytest.fail("a jitted reset + step of 256 envs did not finish in 300 s (XLA CPU hang)")
    assert out.returncode == 0, out.stderr[-2000:]
    assert math.isfinite(float(out.stdout.split()[-1]))
