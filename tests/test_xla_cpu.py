"""mjx_fetch.xla_cpu: when the CPU fusion-emitter flag is added to XLA_FLAGS, and when not."""

from __future__ import annotations

import os

import pytest

from mjx_fetch import xla_cpu


@pytest.fixture
def fresh(monkeypatch):
    """configure() as on a fresh process: a tested jaxlib, no JAX backend yet."""
    monkeypatch.setattr(xla_cpu, "_backends_exist", lambda: False)
    monkeypatch.setattr(xla_cpu.importlib.metadata, "version", lambda name: "0.10.2")


def test_the_test_process_runs_with_the_flag():
    # conftest imports mjx_fetch before any backend starts, on the pinned jaxlib.
    assert xla_cpu.FLAG in os.environ.get("XLA_FLAGS", "").split()


def test_flag_is_appended_to_the_users_flags(fresh):
    environ = {"XLA_FLAGS": "--xla_force_host_platform_device_count=2"}
    assert xla_cpu.configure(environ)
    assert environ["XLA_FLAGS"] == (
        "--xla_force_host_platform_device_count=2 --xla_cpu_use_fusion_emitters=false"
    )
    empty = {}
    assert xla_cpu.configure(empty) and empty["XLA_FLAGS"] == xla_cpu.FLAG


@pytest.mark.parametrize(
    "environ",
    [
        {"XLA_FLAGS": "--xla_cpu_use_fusion_emitters=true"},  # the user's choice wins
        {"MJX_FETCH_KEEP_XLA_FLAGS": "1"},
    ],
)
def test_the_users_choice_is_left_alone(fresh, environ):
    before = dict(environ)
    assert not xla_cpu.configure(environ)
    assert environ == before


def test_untested_jaxlib_or_a_started_backend_is_left_alone(fresh, monkeypatch):
    environ = {}
    monkeypatch.setattr(xla_cpu.importlib.metadata, "version", lambda name: "0.12.0")
    assert not xla_cpu.configure(environ) and environ == {}  # it might abort on the flag
    monkeypatch.setattr(xla_cpu.importlib.metadata, "version", lambda name: "0.10.2")
    monkeypatch.setattr(xla_cpu, "_backends_exist", lambda: True)
    assert not xla_cpu.configure(environ) and environ == {}  # too late to act
