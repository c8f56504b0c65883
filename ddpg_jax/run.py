"""A training run as train.py drives it: configuration, run directory, epoch loop.

Two steps, so that every check happens before anything is written:

* :func:`plan_run` turns the options given on the command line (by field name)
  into a :class:`Setup`: the full :class:`~ddpg_jax.spec.RunSpec` (env config,
  DDPG config, seed, epochs; built and checked by :mod:`ddpg_jax.spec`), the
  run directory, and whether it resumes. It refuses a run
  directory that already holds a run (without resume) and a resume whose
  options contradict the stored run; on a CPU-only machine it swaps a Fetch
  run that would take hours for a small one that checks the setup.
* :func:`train` builds the env, checks that the buffer and rollouts fit in
  memory, then writes ``config.json``, compiles, and runs epochs: each one
  trains (one jitted call), evaluates the deterministic policy, saves an orbax
  checkpoint, appends a row to ``metrics.csv`` and writes TensorBoard scalars.

A run directory holds ``config.json``, ``metrics.csv``, ``tb/`` (TensorBoard
events) and ``checkpoints/<epoch>/`` (the last few). Resuming restores the
last checkpoint; with the buffer saved (``save_buffer``) it continues exactly
as the uninterrupted run would have (same seed, same device): evaluation keys
come from (seed, epoch) and everything else from the checkpointed state.

Reading a run directory back (its policy, for evaluation) is :mod:`ddpg_jax.trained`.

Failures a user can fix raise :class:`~ddpg_jax.spec.RunError` with a one-line message.
"""

from __future__ import annotations

import contextlib
import dataclasses
import datetime
import functools
import importlib.metadata
import itertools
import json
import math
import os
import platform
import signal
import sys
import threading
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Protocol

import jax
import jax.numpy as jnp

from ddpg_jax import parallel, resources
from ddpg_jax import replay as replay_lib
from ddpg_jax.checkpoint import Checkpointer, abstract_like
from ddpg_jax.config import DDPGConfig
from ddpg_jax.run_logging import MetricsCSV, TensorBoardLog, read_metrics_csv
from ddpg_jax.spec import (
    DDPG_FIELDS,
    POINT_ENV_FIELDS,
    RUN_FIELDS,
    ResumeMismatch,
    RunError,
    RunSpec,
    build_spec,
    check_curriculum,
    describe_changes,
    env_field_names,
    make_env,
    merge_changes,
    option_error,
    option_flag,
    resumed_spec,
    spec_after,
    spec_from_config,
    stage_due,
    stage_gate,
    stage_when,
)
from ddpg_jax.training import TrainState, env_steps, init_train_state, make_evaluate
from ddpg_jax.training import make_train_epoch as _make_train_epoch

RUN_MARKERS = ("config.json", "metrics.csv", "checkpoints", "tb")
DEFAULT_JAX_CACHE = "~/.cache/mjx_fetch_her/jax"

# Without an accelerator, a Fetch run estimated longer than this (MJX on CPU
# runs ~400 env steps/s) is replaced by a small one that finishes in a few
# minutes (the compiles dominate): it checks the whole pipeline, learns nothing.
SLOW_CPU_SECONDS = 15 * 60
SMALL_CPU_ENV = {"episode_length": 10}
SMALL_CPU_DDPG = dict(
    num_envs=2, rollouts_per_cycle=1, n_cycles=1, n_batches=4, batch_size=32, n_test_rollouts=2
)
SMALL_CPU_BUFFER = 10_000
EVAL_KEY_STREAM = 0x5EED  # evaluation keys: fold_in(fold_in(PRNGKey(seed), this), epoch)


class NonFiniteError(RunError):
    """A loss turned non-finite: the run stopped without saving the bad state."""

    exit_code = 3


def small_cpu_spec(spec: RunSpec) -> RunSpec:
    """The spec with the small CPU configuration (short episodes, one tiny epoch)."""
    env_config = {**spec.env_config, **SMALL_CPU_ENV}
    ddpg = dataclasses.replace(
        spec.ddpg, **SMALL_CPU_DDPG, buffer_size=min(spec.ddpg.buffer_size, SMALL_CPU_BUFFER)
    )
    # One epoch: no curriculum stage begins (spec_after has checked them).
    return dataclasses.replace(
        spec, env_config=env_config, ddpg=ddpg, epochs=1, curriculum=(), stages_begun=0
    )


def _shrunk_flags(options: Mapping[str, Any], spec: RunSpec, small: RunSpec | None) -> list[str]:
    """The flags given (as "--num-envs 256") whose value the small CPU spec replaces."""
    if small is None:
        return []

    def values(s: RunSpec) -> dict:
        return {**s.env_config, **dataclasses.asdict(s.ddpg), "epochs": s.epochs}

    given, shrunk = values(spec), values(small)
    return [
        f"{option_flag(name)} {options[name]}"
        for name in shrunk
        if name in options and given[name] != shrunk[name]
    ]


# ------------------------------------------------------------ planning


@dataclasses.dataclass(frozen=True)
class Setup:
    """A planned run: what to compute, where, and how."""

    spec: RunSpec
    run_dir: Path
    resume: bool
    args: dict  # the options given, for config.json
    # --run-dir was not given: run_dir is the default name, which a run started
    # in the same second may have taken first (the run then takes NAME-2, ...).
    default_name: bool = False
    notice: str | None = None  # the no-accelerator notice, if any
    keep_checkpoints: int = 3
    jax_cache_dir: str | None = None
    debug_nan_epoch: int | None = None  # tests: poison the critic before this epoch
    debug_nan_params_epoch: int | None = None  # tests: poison the actor after this epoch
    # Stop (checkpointed, resumable) after the epoch that ends past this many
    # seconds of this process's wall clock, compile included; None: no limit.
    time_limit: float | None = None
    # Store the replay buffer in the last checkpoint this process writes (time
    # limit, signal or final epoch) even without spec.save_buffer: pieces of a
    # run resume exactly at one buffer write each.
    save_buffer_at_stop: bool = False
    devices: int = 1  # local devices the envs and the buffer are spread over (data parallel)
    # A resume's changed fields (RESUME_CHANGEABLE's and the reward bounds): name -> (old, new).
    changes: dict = dataclasses.field(default_factory=dict)
    # Of those, what curriculum stages that the checkpoint had passed changed (they begin
    # as the resume starts: the process stopped before it recorded them).
    stage_changes: dict = dataclasses.field(default_factory=dict)


def holds_run(run_dir: Path) -> bool:
    return any((run_dir / name).exists() for name in RUN_MARKERS)


def read_run_config(run_dir: Path) -> dict:
    path = run_dir / "config.json"
    if not path.is_file():
        raise RunError(f"{run_dir} holds no run to resume (no config.json)")
    try:
        return json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise RunError(f"cannot read {path}: {e}") from None


def default_run_dir(spec: RunSpec, now: datetime.datetime | None = None) -> Path:
    now = now or datetime.datetime.now()
    return Path("runs") / f"{spec.name}-{now.strftime('%Y%m%d-%H%M%S')}"


def resolve_jax_cache_dir(value: str | None) -> str | None:
    """--jax-cache-dir, else $JAX_COMPILATION_CACHE_DIR, else the default; '' or 'none': off."""
    if value is None:
        value = os.environ.get("JAX_COMPILATION_CACHE_DIR") or DEFAULT_JAX_CACHE
    if value.strip().lower() in ("", "none", "off"):
        return None
    return str(Path(value).expanduser())


def plan_run(options: Mapping[str, Any], *, backend: str | None = None) -> Setup:
    """The Setup for the options given (by field name; absent = not given).

    Besides EnvConfig, DDPGConfig and RUN_FIELDS fields, options may hold
    run_dir, resume (True or a run directory), allow_slow_cpu,
    keep_checkpoints, jax_cache_dir, debug_nan_epoch, debug_nan_params_epoch, time_limit,
    save_buffer_at_stop
    and devices (default: all local devices).
    """
    options = dict(options)
    backend = backend or jax.default_backend()
    run_dir = options.pop("run_dir", None)
    resume = options.pop("resume", None)
    allow_slow_cpu = bool(options.pop("allow_slow_cpu", False))
    control = dict(
        keep_checkpoints=options.pop("keep_checkpoints", 3),
        jax_cache_dir=resolve_jax_cache_dir(options.pop("jax_cache_dir", None)),
        debug_nan_epoch=options.pop("debug_nan_epoch", None),
        debug_nan_params_epoch=options.pop("debug_nan_params_epoch", None),
        time_limit=options.pop("time_limit", None),
        save_buffer_at_stop=bool(options.pop("save_buffer_at_stop", False)),
    )
    devices = _check_devices(options.pop("devices", None))
    limit = control["time_limit"]
    if limit is not None and (not isinstance(limit, (int, float)) or not limit > 0):
        raise RunError(f"--time-limit must be a number of seconds > 0, got {limit!r}")
    if not isinstance(control["keep_checkpoints"], int) or control["keep_checkpoints"] < 1:
        raise RunError(
            f"--keep-checkpoints must be a positive int, got {control['keep_checkpoints']!r}"
        )
    known = set(DDPG_FIELDS) | set(RUN_FIELDS) | set(POINT_ENV_FIELDS) | set(env_field_names())
    unknown = sorted(set(options) - known)
    if unknown:
        raise RunError(f"unknown options: {', '.join(unknown)}")
    args = {k: v for k, v in options.items()}
    args.update(run_dir=run_dir, resume=resume, allow_slow_cpu=allow_slow_cpu)

    if isinstance(resume, str):
        if run_dir is not None and Path(run_dir).resolve() != Path(resume).resolve():
            raise RunError(f"--resume {resume} and --run-dir {run_dir} name different runs")
        run_dir = resume
    if resume:
        if run_dir is None:
            raise RunError("--resume needs a run directory: --resume RUN_DIR")
        run_dir = Path(run_dir)
        stored = spec_from_config(read_run_config(run_dir), run_dir / "config.json")
        # A stage whose epoch the checkpoint has passed (the process stopped as it
        # began) begins now, before the options: what they change wins.
        epoch = _checkpointed_epoch(run_dir, stored)
        success = test_success_at(run_dir, epoch) if epoch else None  # 0: no stage pending
        unknown = _gate_unknown(stored, epoch, success)
        stored, begun = spec_after(stored, epoch, gated=True, test_success=success)
        if "curriculum" in options:
            epochs = options.get("epochs", stored.epochs)
            given = check_curriculum(options["curriculum"], stored.env, epochs)
            if given != stored.curriculum:
                raise RunError(
                    f"--curriculum: {run_dir}'s schedule is part of the run and a resume "
                    "keeps it; resume without --curriculum or start a new --run-dir"
                )
        try:
            requested, changes = resumed_spec(stored, options)
        except ResumeMismatch as e:
            raise RunError(f"{run_dir} holds a run with another configuration: {e}") from None
        _check_divisible(requested, devices)
        notices = [unknown, _curriculum_notice(requested, changes)]
        if backend == "cpu":
            notices.insert(0, _cpu_resume_notice(requested, run_dir, allow_slow_cpu))
        return Setup(
            spec=requested,
            run_dir=run_dir,
            resume=True,
            args=args,
            notice="\n".join(n for n in notices if n) or None,
            devices=devices,
            changes=merge_changes(begun, changes),
            stage_changes=begun,
            **control,
        )

    spec = build_spec(options)
    spec_after(spec, spec.epochs, new_run=True)  # each stage is a valid config, and a change
    notice = None
    if backend == "cpu":
        replace = not allow_slow_cpu and resources.estimate_cpu_seconds(spec) > SLOW_CPU_SECONDS
        small = small_cpu_spec(spec) if replace else None
        notice = resources.cpu_notice(spec, small, _shrunk_flags(options, spec, small))
        spec = small or spec
    default_name = run_dir is None
    run_dir = default_run_dir(spec) if default_name else Path(run_dir)
    if holds_run(run_dir):
        raise RunError(
            f"{run_dir} already holds a run: pass --resume to continue it, or choose another --run-dir"
        )
    if run_dir.exists() and not run_dir.is_dir():
        raise RunError(f"--run-dir {run_dir} exists and is not a directory")
    _check_creatable(run_dir, "--run-dir")
    _check_divisible(spec, devices)
    return Setup(
        spec=spec,
        run_dir=run_dir,
        resume=False,
        args=args,
        notice=notice,
        devices=devices,
        default_name=default_name,
        **control,
    )


def _check_creatable(path: Path, flag: str) -> None:
    """RunError unless ``path`` is a directory or its nearest existing parent is a
    writable one (checked before the env is built; make_dir catches the rest)."""
    parent = path.absolute()
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise RunError(f"{flag} {path}: cannot create it ({parent} is not a directory)")
    if parent != path.absolute() and not os.access(parent, os.W_OK | os.X_OK):
        raise RunError(f"{flag} {path}: cannot create it ({parent} is not writable)")


def _cpu_resume_notice(spec: RunSpec, run_dir: Path, allow_slow_cpu: bool) -> str | None:
    """The no-accelerator notice of a resume; RunError when it would run for long.

    A new run on CPU is shrunk to a small one; a resume cannot be (its buffer
    and networks fix its shape), so one that would take longer than
    SLOW_CPU_SECONDS needs --allow-slow-cpu.
    """
    try:
        left = max(spec.epochs - checkpoint_epoch(run_dir), 0)
    except RunError:  # no checkpoint: the resume itself says so
        return None
    if left == 0:
        return None
    text = resources.cpu_resume_text(spec, left)
    if not allow_slow_cpu and resources.estimate_cpu_seconds(spec, left) > SLOW_CPU_SECONDS:
        raise RunError(
            f"{text}. A resume keeps the run's configuration, so it cannot shrink to a "
            "small one: resume it on a GPU, or pass --allow-slow-cpu to resume on CPU anyway"
        )
    return f"{text}."


def _curriculum_notice(spec: RunSpec, changes: dict) -> str | None:
    """What a resume should know of the stages to come: those it overrides or cuts off."""
    notes = []
    for stage in spec.pending_stages:
        begins, values = stage[:2]
        if begins >= spec.epochs:
            notes.append(f"the stage {stage_when(stage)} is past --epochs {spec.epochs}")
        elif again := [option_flag(name) for name in values if name in changes]:
            notes.append(f"the stage {stage_when(stage)} sets {', '.join(again)} again")
    return f"note (curriculum): {'; '.join(notes)}" if notes else None


def test_success_at(run_dir: str | Path, epoch: int) -> float | None:
    """Epoch ``epoch``'s test success in the run's metrics.csv (None: no such row)."""
    for row in read_metrics_csv(Path(run_dir) / "metrics.csv"):
        if row.get("epoch") == str(epoch) and row.get("test/is_success"):
            return float(row["test/is_success"])
    return None


def _gate_unknown(spec: RunSpec, epoch: int, test_success: float | None) -> str | None:
    """A note for a resume whose next stage is gated and due by its epoch, but whose
    metrics.csv has no test success for the checkpointed epoch (an edited or lost file)."""
    stage = spec.pending_stages[0] if spec.pending_stages else None
    if not epoch or test_success is not None or stage is None or stage_gate(stage) is None:
        return None
    if stage[0] > epoch:
        return None
    return (
        f"note (curriculum): metrics.csv has no test success for epoch {epoch}, so the "
        f"stage {stage_when(stage)} waits for the next epoch's"
    )


def _checkpointed_epoch(run_dir: Path, spec: RunSpec) -> int:
    """The run's newest checkpoint epoch (0: none); read only when a stage is pending."""
    if not spec.pending_stages:
        return 0
    try:
        return checkpoint_epoch(run_dir)
    except RunError:  # no checkpoint yet
        return 0


def _check_devices(value) -> int:
    """--devices: 1 ..  the local device count; None: all local devices."""
    available = jax.local_device_count()
    if value is None:
        return available
    if not isinstance(value, int) or isinstance(value, bool) or not 1 <= value <= available:
        raise RunError(
            f"--devices must be an int in [1, {available}] (the local devices), got {value!r}"
        )
    return value


def _check_divisible(spec: RunSpec, devices: int) -> None:
    try:
        parallel.check_config(spec.ddpg, devices)
    except ValueError as e:
        raise option_error(e, DDPG_FIELDS) from None


# ------------------------------------------------------------- training


class Events(Protocol):
    """What train() reports, for the CLI to print."""

    def message(self, text: str) -> None: ...
    def start(self, first_epoch: int, total_epochs: int) -> None: ...
    def epoch(self, record: dict) -> None: ...
    def close(self) -> None: ...


class QuietEvents:
    def message(self, text: str) -> None:
        pass

    def start(self, first_epoch: int, total_epochs: int) -> None:
        pass

    def epoch(self, record: dict) -> None:
        pass

    def close(self) -> None:
        pass


@dataclasses.dataclass
class RunResult:
    run_dir: Path
    epoch: int  # last completed (and checkpointed) epoch
    records: list = dataclasses.field(default_factory=list)  # this process's epoch records
    stopped_by: int | None = None  # the signal that stopped the run early
    time_limit_reached: bool = False  # stopped early by Setup.time_limit
    buffer_saved: bool = False  # the last checkpoint written holds the replay buffer


class GracefulStop:
    """The first SIGINT/SIGTERM asks the loop to stop after the current epoch.

    The handlers then go back to the default action, so a second signal ends
    the process at once (orbax's atomic saves keep the previous checkpoints).
    ``saved_epoch`` (the loop keeps it current) is the checkpoint a resume
    would then start from; the message names it. Installs handlers only in
    the main thread.
    """

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self, saved_epoch: int = 0):
        self.signum: int | None = None
        self.saved_epoch = saved_epoch
        self._previous: dict = {}

    def __enter__(self) -> GracefulStop:
        if threading.current_thread() is threading.main_thread():
            self._previous = {s: signal.signal(s, self._handle) for s in self.SIGNALS}
        return self

    def _handle(self, signum, frame) -> None:
        self.signum = signum
        for s in self.SIGNALS:
            signal.signal(s, signal.SIG_DFL)
        if self.saved_epoch:
            fallback = f"a resume then starts from epoch {self.saved_epoch}, the last checkpoint"
        else:
            fallback = "no checkpoint is written yet"
        sys.stderr.write(
            f"\n{signal.Signals(signum).name}: stopping after the current epoch and its "
            f"checkpoint (send it again to abort at once: {fallback})\n"
        )
        sys.stderr.flush()

    def __exit__(self, *exc) -> None:
        for s, handler in self._previous.items():
            signal.signal(s, handler)

    @property
    def requested(self) -> bool:
        return self.signum is not None


def configure_jax_cache(path: str | None) -> None:
    """Points JAX's persistent compilation cache at ``path`` (None: leaves it as it is)."""
    if path is None:
        return
    current = jax.config.jax_compilation_cache_dir
    if current == path:
        return
    make_dir(Path(path), "--jax-cache-dir")
    jax.config.update("jax_compilation_cache_dir", path)
    # Cache every program, not only those that compiled slowly this time: whether
    # a resume finds its program must not depend on how loaded the machine was.
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    if current:
        # The cache binds its directory once; a new one needs a reset (private API).
        with contextlib.suppress(Exception):
            from jax._src import compilation_cache

            compilation_cache.reset_cache()


def env_sizes(env) -> dict:
    return {
        "observation_size": int(env.observation_size),
        "goal_size": int(env.goal_size),
        "action_size": int(env.action_size),
        "episode_length": int(env.episode_length),
    }


VERSIONED_PACKAGES = (
    "jax",
    "jaxlib",
    "flax",
    "optax",
    "orbax-checkpoint",
    "brax",
    "mujoco",
    "mujoco-mjx",
    "numpy",
    "tensorboardX",
    "mjx-fetch-her",
)


def versions() -> dict:
    out = {"python": platform.python_version()}
    for package in VERSIONED_PACKAGES:
        try:
            out[package] = importlib.metadata.version(package)
        except importlib.metadata.PackageNotFoundError:
            out[package] = None
    return out


def device_info() -> dict:
    devices = jax.devices()
    return {
        "backend": jax.default_backend(),
        "device_kind": devices[0].device_kind,
        "devices": [str(d) for d in devices],
        "host": platform.node(),
    }


def _now() -> str:
    return datetime.datetime.now().isoformat(timespec="seconds")


def _write_json(path: Path, values: dict) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(values, indent=2, default=str) + "\n")
    os.replace(tmp, path)


def eval_key(seed: int, epoch: int) -> jax.Array:
    """The evaluation key of an epoch: independent of training, the same on resume."""
    return jax.random.fold_in(jax.random.fold_in(jax.random.PRNGKey(seed), EVAL_KEY_STREAM), epoch)


def compile_hint(spec: RunSpec, backend: str) -> str:
    if spec.env == "point":
        return "a few seconds"
    if backend == "cpu":  # the two programs compile in two threads (_in_daemon_threads)
        return "1-2 min on CPU"
    return "~30-60 s"


def compile_functions(env, config: DDPGConfig, ts: TrainState, mesh=None):
    """(train_epoch, evaluate), compiled ahead of time for ``ts``'s shapes.

    With ``mesh`` the epoch is data parallel (ts in parallel.state_specs'
    layout); the evaluation runs on the replicated policy.

    The two compile in parallel (XLA releases the GIL while it compiles; on CPU
    each MJX compile takes tens of seconds), in daemon threads so that Ctrl-C
    does not wait for them.
    """
    lowered = [function.lower(*args) for function, args in programs(env, config, ts, mesh)]
    return _in_daemon_threads(*(program.compile for program in lowered))


def _timed_compile(env, config: DDPGConfig, ts: TrainState, mesh, events: Events):
    """(train_epoch, evaluate, seconds) of compile_functions, the time reported."""
    start = time.perf_counter()
    train_epoch, evaluate = compile_functions(env, config, ts, mesh)
    seconds = time.perf_counter() - start
    events.message(f"compiled in {seconds:.1f} s")
    return train_epoch, evaluate, seconds


def programs(env, config: DDPGConfig, ts: TrainState, mesh=None):
    """((train_epoch, args), (evaluate, args)): the jitted programs a run compiles.

    The arguments are those the run calls them with, up to their values:
    ``ts`` for the epoch, the policy and an evaluation key for the evaluation.
    """
    return (
        (_make_train_epoch(env, config, mesh=mesh), (ts,)),
        (make_evaluate(env, config), (ts.actor_params, ts.normalizer, eval_key(0, 0))),
    )


class _Background:
    """``function()`` in a daemon thread (XLA releases the GIL while it compiles).

    ``result()`` waits for it in short joins, so that a signal reaches the
    main thread meanwhile, and re-raises its error in the caller's thread.
    """

    def __init__(self, function, name: str | None = None):
        self._value = self._error = None
        self._thread = threading.Thread(target=self._work, args=(function,), name=name, daemon=True)
        self._thread.start()

    def _work(self, function) -> None:
        try:
            self._value = function()
        except BaseException as e:  # re-raised by result()
            self._error = e

    @property
    def running(self) -> bool:
        return self._thread.is_alive()

    def result(self):
        while self._thread.is_alive():
            self._thread.join(0.2)
        if self._error is not None:
            raise self._error
        return self._value


def _in_daemon_threads(*functions):
    jobs = [_Background(function) for function in functions]
    return tuple(job.result() for job in jobs)


STAGE_COMPILE_THREAD = "curriculum-stage-compile"


@dataclasses.dataclass
class _StageAhead:
    """The next curriculum stage, its env built and its programs compiled in the
    background while the epochs before it train (the host waits on the device then)."""

    spec: RunSpec
    changes: dict
    job: _Background  # -> (env, train_epoch, evaluate, seconds it took)

    @classmethod
    def start(cls, spec: RunSpec, ts: TrainState, mesh) -> _StageAhead | None:
        if not spec.pending_stages:
            return None
        stage_spec, changes = spec_after(spec, spec.pending_stages[0][0])
        # Lowered for the state's shapes and shardings, not its arrays, which a
        # donating epoch consumes while this compiles.
        shapes = abstract_like(ts)

        def build():
            start = time.perf_counter()
            env = make_env(stage_spec)
            programs = compile_functions(env, stage_spec.ddpg, shapes, mesh)
            return env, *programs, time.perf_counter() - start

        return cls(stage_spec, changes, _Background(build, name=STAGE_COMPILE_THREAD))

    def programs(self, ts: TrainState, mesh, events: Events):
        """(env, train_epoch, evaluate, seconds the run waited for them). Should the
        background compile have failed, the stage compiles here, in the foreground, and
        a real error shows there."""
        start = time.perf_counter()
        try:
            env, train_epoch, evaluate, took = self.job.result()
            waited = time.perf_counter() - start
            events.message(f"compiled in the background in {took:.1f} s (waited {waited:.1f} s)")
            return env, train_epoch, evaluate, waited
        except Exception as e:
            events.message(
                f"warning: the stage's background compile failed ({type(e).__name__}: "
                f"{str(e).strip()[:200]}); compiling it now"
            )
        env = make_env(self.spec)
        train_epoch, evaluate, _ = _timed_compile(env, self.spec.ddpg, ts, mesh, events)
        return env, train_epoch, evaluate, time.perf_counter() - start


def _check_memory(env, config: DDPGConfig, shapes: TrainState, events: Events) -> None:
    estimate = resources.estimate_memory(env, config, shapes)
    available, where = resources.available_memory()
    problem = resources.memory_problem(estimate, available, where)
    if problem:
        raise RunError(problem)
    events.message(resources.memory_summary(estimate, available, where))


def _check_compiled_memory(compiled: dict, shapes: TrainState, events: Events) -> None:
    """XLA's temporaries beside the state: refuses a run that would run out of memory."""
    temps = {name: resources.compiled_temp_bytes(c) for name, c in compiled.items()}
    if any(t is None for t in temps.values()):
        return
    text = ", ".join(f"{name} {resources.size_text(t)}" for name, t in temps.items())
    events.message(f"XLA temporaries: {text}")
    available, where = resources.available_memory()
    if available is not None and max(temps.values()) > resources.MEMORY_HEADROOM * available:
        raise RunError(
            f"XLA needs {resources.size_text(max(temps.values()))} of temporaries ({text}) "
            f"beside the {resources.size_text(resources.tree_bytes(shapes))} train state, but "
            f"only {resources.size_text(available)} is free on {where}: lower --num-envs, "
            "--eval-episodes or --batch-size"
        )


def check_stored_sizes(stored_config: dict, env, run_dir: Path) -> None:
    """RunError (one line) when config.json's env sizes are not ``env``'s: its checkpoints
    would not fit (a resume's and load_policy's check)."""
    sizes, stored = env_sizes(env), stored_config.get("env_sizes")
    if stored is not None and stored != sizes:
        raise RunError(
            f"{run_dir} was trained on an env of sizes {stored}, this env has {sizes}: "
            "its checkpoints do not fit"
        )


def _per_device(env, config: DDPGConfig, devices: int) -> tuple[DDPGConfig, TrainState]:
    """What one device holds of a data-parallel run: its config's share and state shapes."""
    capacity = parallel.shard_capacity(config.capacity_episodes(env.episode_length), devices)
    local = dataclasses.replace(
        config,
        num_envs=config.num_envs // devices,
        batch_size=config.batch_size // devices,
        buffer_size=capacity // devices * env.episode_length,
    )
    init = functools.partial(init_train_state, env=env, config=local)
    return local, jax.eval_shape(init, jax.random.PRNGKey(0))


def make_dir(path: Path, flag: str) -> None:
    """mkdir -p, or a RunError naming the flag that gave the path."""
    try:
        Path(path).mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise RunError(f"{flag} {path}: cannot create it ({e.strerror or e})") from None


def _claim_run_dir(setup: Setup) -> Path:
    """The new run's directory, claimed by creating its config.json exclusively:
    of two processes started into one directory, the second one stops (or, with
    the default name, takes the next free NAME-2, NAME-3, ...) instead of both
    writing into it."""
    first = setup.run_dir
    later = (first.with_name(f"{first.name}-{n}") for n in itertools.count(2))
    for run_dir in itertools.chain([first], later if setup.default_name else []):
        if run_dir != first and holds_run(run_dir):
            continue
        make_dir(run_dir, "--run-dir")
        try:
            os.close(os.open(run_dir / "config.json", os.O_WRONLY | os.O_CREAT | os.O_EXCL))
            return run_dir
        except FileExistsError:
            continue
    raise RunError(
        f"{first} already holds a run, started since this one was planned: choose another --run-dir"
    )


def _write_new_config(setup: Setup, env) -> Path:
    run_dir = _claim_run_dir(setup)
    config = {
        "spec": setup.spec.to_dict(),
        "env_sizes": env_sizes(env),
        "args": setup.args,
        "cpu_notice": setup.notice,
        "versions": versions(),
        "device": device_info(),
        "train_devices": setup.devices,
        "created": _now(),
        "resumes": [],
    }
    _write_json(run_dir / "config.json", json.loads(json.dumps(config, default=str)))
    return run_dir


def _update_spec(stored_config: dict, spec: RunSpec, changes: dict) -> None:
    """config.json's spec takes the changed fields, the curriculum's progress and the
    given reward bounds of ``spec`` (the rest stays as written, as older versions
    wrote it)."""
    stored = stored_config["spec"]
    for name in changes:
        if name in DDPG_FIELDS:
            stored["ddpg"][name] = getattr(spec.ddpg, name)
        else:
            stored["env_config"][name] = spec.env_config[name]
    if spec.curriculum:
        stored.update(stages_begun=spec.stages_begun)
    if "given_bounds" in stored or spec.given_bounds:  # a run stored before it: only if any
        stored["given_bounds"] = list(spec.given_bounds)


def _record_resume(setup: Setup, stored_config: dict, from_epoch: int) -> None:
    resume = {"from_epoch": from_epoch, "epochs": setup.spec.epochs, "time": _now()}
    resume.update(versions=versions(), device=device_info(), train_devices=setup.devices)
    if setup.changes:
        resume["changed"] = {name: list(values) for name, values in setup.changes.items()}
    stored_config.setdefault("resumes", []).append(resume)
    if setup.stage_changes:
        _append_stage(stored_config, from_epoch, setup.stage_changes)
    stored_config["spec"].update(epochs=setup.spec.epochs, save_buffer=setup.spec.save_buffer)
    _update_spec(stored_config, setup.spec, setup.changes)
    _write_json(setup.run_dir / "config.json", stored_config)


def _append_stage(config: dict, after_epoch: int, changes: dict) -> None:
    stage = {"after_epoch": after_epoch, "time": _now()}
    stage["changed"] = {name: list(values) for name, values in changes.items()}
    config.setdefault("stages", []).append(stage)


def _record_stage(run_dir: Path, spec: RunSpec, after_epoch: int, changes: dict) -> None:
    """config.json records a curriculum stage that began, and its spec is the new one."""
    config = read_run_config(run_dir)
    _append_stage(config, after_epoch, changes)
    _update_spec(config, spec, changes)
    _write_json(run_dir / "config.json", config)


def _restore(
    checkpointer: Checkpointer, epoch: int, shapes: TrainState, env, config, events, devices=1
):
    """(train_state, wall time of the run at that checkpoint).

    ``shapes`` may carry shardings (parallel.with_shardings): the state then
    lands in that layout.
    """
    events.message(f"restoring epoch {epoch} from {checkpointer.directory} ...")
    fresh_replay = functools.partial(
        replay_lib.init_replay,
        replay_lib.EpisodeSpec.from_env(env),
        parallel.shard_capacity(config.capacity_episodes(env.episode_length), devices),
    )
    replay_sharding = jax.tree.map(lambda s: s.sharding, shapes.replay)
    if all(s is not None for s in jax.tree.leaves(replay_sharding)):
        fresh_replay = jax.jit(fresh_replay, out_shardings=replay_sharding)
    try:
        ts, meta = checkpointer.restore(shapes, epoch, fresh_replay=fresh_replay)
    except Exception as e:  # orbax reports mismatched trees and shapes in many ways
        text = str(e).strip()
        first = text.splitlines()[0] if text else type(e).__name__
        raise RunError(
            f"checkpoint {epoch} in {checkpointer.directory} does not fit this configuration: "
            f"{first}"
        ) from None
    if meta.get("buffer_missing"):
        events.message(
            f"warning: checkpoint {epoch} was saved with its replay buffer, but its 'replay' "
            "folder is missing (copied without it?): "
            "resuming with an empty one, so the run will not match an uninterrupted one"
        )
    elif not meta.get("has_buffer"):
        events.message(
            "warning: the checkpoint holds no replay buffer (saved without --save-buffer, "
            "or without --save-buffer-at-stop, or a signal came while it was being written): "
            "resuming with an empty one, so the run will not match an uninterrupted one"
        )
    return ts, float(meta.get("wall_time", 0.0))


def _poison(ts: TrainState, field: str = "critic_params") -> TrainState:
    return ts.replace(**{field: jax.tree.map(lambda x: x * jnp.nan, getattr(ts, field))})


@jax.jit
def _learner_finite(ts: TrainState) -> jax.Array:
    """Whether every float of the networks, their targets, optimisers and the
    normaliser is finite (the replay buffer aside): what a checkpoint must hold."""
    learner = (
        ts.actor_params,
        ts.critic_params,
        ts.target_actor_params,
        ts.target_critic_params,
        ts.actor_opt_state,
        ts.critic_opt_state,
        ts.normalizer,
    )
    leaves = [x for x in jax.tree.leaves(learner) if jnp.issubdtype(x.dtype, jnp.inexact)]
    return jnp.all(jnp.stack([jnp.isfinite(x).all() for x in leaves]))


def _nonfinite_error(
    metrics: dict, epoch: int, config: DDPGConfig, checkpointer, ts: TrainState
) -> RunError | None:
    """The error that stops a run before it saves a state it could not go on
    from: a non-finite loss, or non-finite parameters (the last update's, which
    no loss of the epoch saw)."""
    losses = (metrics["loss/critic"], metrics["loss/actor"])
    if metrics["health/nonfinite_updates"] or not all(math.isfinite(x) for x in losses):
        what = (
            f"non-finite loss in epoch {epoch}: {metrics['health/nonfinite_updates']:.0f} of "
            f"{config.n_cycles * config.n_batches} updates (loss/critic={losses[0]}, "
            f"loss/actor={losses[1]})"
        )
    elif not bool(_learner_finite(ts)):
        what = f"non-finite network, optimiser or normaliser state after epoch {epoch}"
    else:
        return None
    last = checkpointer.latest_epoch()
    good = f"epoch {last} in {checkpointer.directory}" if last is not None else "none"
    return NonFiniteError(
        f"{what}; this state was not saved, the last good checkpoint is "
        f"{good}; try lower --actor-lr/--critic-lr or --max-grad-norm"
    )


def train(setup: Setup, events: Events | None = None) -> RunResult:
    """Runs (or resumes) the planned run up to spec.epochs; see the module docstring.

    Raises RunError (NonFiniteError for a non-finite loss) before writing
    anything when the run cannot start, and after the last good checkpoint
    when it cannot go on.
    """
    events = events or QuietEvents()
    process_start = time.perf_counter()
    configure_jax_cache(setup.jax_cache_dir)
    spec, cfg, run_dir = setup.spec, setup.spec.ddpg, setup.run_dir
    if setup.notice:
        events.message(setup.notice)
    fetch = spec.env_config if spec.env == "fetch" else {}
    penalty = fetch.get("collision_penalty", 0.0)
    if fetch.get("obstacle_ghost"):
        extra = (
            " (the obstacle a ghost, not in the paper: it collides with nothing and costs nothing)"
        )
    elif penalty:
        extra = f" (reward: collision penalty {penalty:g} per contact step, not in the paper)"
    else:
        extra = ""
    events.message(f"building the {spec.name} env{extra} ...")
    if spec.pending_stages:
        stages = "; ".join(
            f"{stage_when(stage)}: " + ", ".join(f"{k} {v!r}" for k, v in stage[1].items())
            for stage in spec.pending_stages
        )
        events.message(
            "curriculum (each stage's programs compile while the epochs before it train): " + stages
        )
    env = make_env(spec)
    length = env.episode_length
    stored_config = read_run_config(run_dir) if setup.resume else None
    if stored_config is not None:
        check_stored_sizes(stored_config, env, run_dir)
    devices = setup.devices
    init = functools.partial(init_train_state, env=env, config=cfg, num_devices=devices)
    key = jax.random.PRNGKey(spec.seed)
    shapes = jax.eval_shape(init, key)
    if devices > 1:
        # Data parallel: each device holds 1/devices of the envs, batch and buffer.
        mesh = parallel.make_mesh(jax.local_devices()[:devices])
        shardings = parallel.state_shardings(mesh, shapes)
        device_shapes = _per_device(env, cfg, devices)
        events.message(
            f"data parallel over {devices} devices: {cfg.num_envs // devices} envs, "
            f"{cfg.batch_size // devices} transitions per update and "
            f"{shapes.replay.capacity // devices} buffer episodes each"
        )
    else:
        mesh, shardings = None, jax.sharding.SingleDeviceSharding(jax.devices()[0])
        device_shapes = (cfg, shapes)
    init = jax.jit(init, out_shardings=shardings)
    _check_memory(env, *device_shapes, events)
    if not setup.resume:
        run_dir = _write_new_config(setup, env)

    with contextlib.ExitStack() as stack:
        checkpointer = stack.enter_context(
            Checkpointer(run_dir / "checkpoints", max_to_keep=setup.keep_checkpoints)
        )
        latest = checkpointer.latest_epoch()
        if latest is not None and latest >= spec.epochs:
            trained = resources.count(latest, "epoch")
            if latest > spec.epochs:
                trained += f", more than --epochs {spec.epochs}"
            events.message(
                f"{run_dir} has trained {trained}: nothing to do; "
                f"pass --epochs N with N > {latest} to train further"
            )
            return RunResult(run_dir=run_dir, epoch=latest)
        if setup.resume and latest is None:
            events.message(f"{run_dir} has no checkpoint yet: the run starts from epoch 0")
        if setup.changes:
            events.message(f"resuming with changed settings: {describe_changes(setup.changes)}")
        if latest is None:
            ts, wall_offset = init(key), 0.0
        else:
            template = shapes if mesh is None else parallel.with_shardings(shapes, shardings)
            ts, wall_offset = _restore(
                checkpointer, latest, template, env, cfg, events, devices=devices
            )
        # Committed to the device(s), as restored arrays are: fresh and resumed runs then
        # lower to the same program, which the persistent compilation cache reuses.
        ts = jax.device_put(ts, shardings)
        first_epoch = int(ts.epochs)
        if stored_config is not None:
            last = (stored_config.get("resumes") or [stored_config])[-1]
            stored_devices = last.get("train_devices", 1)
            if first_epoch and stored_devices != devices:
                events.message(
                    f"note: {run_dir} was trained on {stored_devices} device(s), this resume "
                    f"uses {devices}: other RNG streams and buffer shards, so it will not "
                    "match an uninterrupted run"
                )
            _record_resume(setup, stored_config, first_epoch)

        csv_log = MetricsCSV(run_dir / "metrics.csv")
        if dropped := csv_log.truncate_after(first_epoch):
            events.message(f"dropped {dropped} metrics.csv rows logged after epoch {first_epoch}")
        purge_step = env_steps(ts, length) + 1 if first_epoch else None
        tb = TensorBoardLog(run_dir / "tb", purge_step=purge_step)
        stack.callback(tb.close)

        hint = compile_hint(spec, jax.default_backend())
        if setup.jax_cache_dir:
            hint = f"first time takes {hint}; later runs load them from the JAX cache in "
            hint += setup.jax_cache_dir
        else:
            hint = f"takes {hint}; the JAX cache is off, so every run compiles them"
        events.message(f"compiling the training epoch and the evaluation ({hint}) ...")
        train_epoch, evaluate, compile_seconds = _timed_compile(env, cfg, ts, mesh, events)
        compiled = {"train epoch": train_epoch, "evaluation": evaluate}
        _check_compiled_memory(compiled, device_shapes[1], events)

        train_steps, _ = resources.env_steps_per_epoch(spec)
        result = RunResult(run_dir=run_dir, epoch=first_epoch)
        events.start(first_epoch, spec.epochs)
        stop = stack.enter_context(GracefulStop(saved_epoch=first_epoch))
        ahead = _StageAhead.start(spec, ts, mesh)
        stack.push(_finish_stage_compile(lambda: ahead, events))
        # The last epoch's test success, which a gated stage waits for.
        read = first_epoch and spec.pending_stages  # metrics.csv only for a stage to come
        last_success = test_success_at(run_dir, first_epoch) if read else None
        for epoch in range(first_epoch + 1, spec.epochs + 1):
            # Every stage due begins (one waiting on its gate can hold a later one back,
            # which then begins with it, as spec_after does on a resume).
            while spec.pending_stages and stage_due(
                spec.pending_stages[0], epoch - 1, last_success
            ):
                # A stage begins: the same state, trained and evaluated on the new env,
                # whose programs compiled while the epochs before it ran.
                spec, changes, cfg = ahead.spec, ahead.changes, ahead.spec.ddpg
                waiting = " (waiting for its compile)" if ahead.job.running else ""
                events.message(
                    f"curriculum, from epoch {epoch}: {describe_changes(changes)}{waiting}"
                )
                env, train_epoch, evaluate, waited = ahead.programs(ts, mesh, events)
                compile_seconds += waited
                _record_stage(run_dir, spec, epoch - 1, changes)
                ahead = _StageAhead.start(spec, ts, mesh)
            if setup.debug_nan_epoch == epoch:
                ts = _poison(ts)
            start = time.perf_counter()
            ts, metrics = train_epoch(ts)
            metrics = {k: float(v) for k, v in jax.device_get(metrics).items()}
            epoch_seconds = time.perf_counter() - start
            if setup.debug_nan_params_epoch == epoch:
                ts = _poison(ts, "actor_params")
            if error := _nonfinite_error(metrics, epoch, cfg, checkpointer, ts):
                raise error
            start = time.perf_counter()
            test = jax.device_get(
                evaluate(ts.actor_params, ts.normalizer, eval_key(spec.seed, epoch))
            )
            eval_seconds = time.perf_counter() - start
            record = {
                "epoch": epoch,
                "env_steps": env_steps(ts, length),
                "episodes": int(ts.episodes),
                "updates": int(ts.updates),
                "wall_time": wall_offset + time.perf_counter() - process_start,
                "compile_seconds": compile_seconds,  # before this epoch (0: none)
                "epoch_seconds": epoch_seconds,
                "eval_seconds": eval_seconds,
                "env_steps_per_s": train_steps / epoch_seconds,
                **metrics,
                **{f"test/{k}": float(v) for k, v in test.items()},
            }
            meta = {k: record[k] for k in ("epoch", "env_steps", "wall_time")}
            elapsed = time.perf_counter() - process_start
            time_up = (
                setup.time_limit is not None and elapsed >= setup.time_limit and epoch < spec.epochs
            )
            # The epoch's log rows go first: a resume drops rows past its
            # checkpoint, while a row lost after the save would stay lost.
            csv_log.append(record)
            tb.write(record)
            # (A signal that arrives during this save stops the run after it,
            # with the buffer only if this was already the last epoch.)
            last = stop.requested or time_up or epoch == spec.epochs
            with_buffer = spec.save_buffer or (setup.save_buffer_at_stop and last)
            checkpointer.save(epoch, ts, meta, save_buffer=with_buffer)
            stop.saved_epoch = epoch
            result.buffer_saved = with_buffer
            result.records.append(record)
            result.epoch = epoch
            events.epoch(record)
            compile_seconds = 0.0
            last_success = record.get("test/is_success")
            if epoch == spec.epochs and (waiting := _gated_not_begun(spec, epoch, last_success)):
                events.message(waiting)
            if stop.requested:
                result.stopped_by = stop.signum
                break
            if time_up:
                result.time_limit_reached = True
                break
    return result


def _gated_not_begun(spec: RunSpec, epoch: int, test_success: float | None) -> str | None:
    """A note for a run that ends on ``epoch`` (test success ``test_success``) with a
    gated stage that its test success never reached (and any stage behind it)."""
    first = spec.pending_stages[0] if spec.pending_stages else None
    if first is None or stage_gate(first) is None or first[0] >= epoch:
        return None
    if stage_due(first, epoch, test_success):
        return None  # due after this last epoch: it would begin with --epochs raised
    return "note (curriculum): never began, the test success not reaching its gate: " + (
        "; ".join(f"the stage {stage_when(s)}" for s in spec.pending_stages)
    )


def _finish_stage_compile(ahead, events: Events):
    """An exit callback (ExitStack.push) for a run that stops before the stage it is
    compiling ahead: it waits for that compile, since a daemon thread still inside XLA
    while the interpreter shuts down can crash the process. Not after a second Ctrl-C."""

    def finish(exc_type, exc, tb) -> bool:
        stage = ahead()
        interrupted = exc_type is not None and not issubclass(exc_type, Exception)
        if stage is not None and stage.job.running and not interrupted:
            events.message("finishing the next curriculum stage's compile before exiting ...")
            with contextlib.suppress(Exception):  # the stage never ran: its error is moot
                stage.job.result()
        return False

    return finish


# ------------------------------------------------ a run read back


def checkpoint_epoch(run_dir: str | Path, epoch: int | None = None) -> int:
    """The newest kept checkpoint's epoch, or ``epoch`` once checked to be kept.

    Read without building the run's env. RunError (one line) when there is no
    checkpoint, or ``epoch`` is not one of those kept (the message lists them).
    """
    from ddpg_jax.checkpoint import check_kept, kept_epochs_read_only

    checkpoints = Path(run_dir) / "checkpoints"
    try:
        return check_kept(checkpoints, epoch, kept_epochs_read_only(checkpoints))
    except FileNotFoundError:
        raise missing_checkpoint(run_dir) from None
    except LookupError as e:
        raise RunError(str(e)) from None


def missing_checkpoint(run_dir: str | Path) -> RunError:
    return RunError(f"{run_dir} holds no checkpoint (nothing in {Path(run_dir) / 'checkpoints'})")
