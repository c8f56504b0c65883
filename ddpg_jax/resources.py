"""What a run will cost before it starts: wall time on CPU, and device memory.

* CPU time: MJX on a CPU runs a few hundred env steps per second at a few
  envs, up to about two thousand at hundreds, so a Fetch run sized for a GPU
  would take days there; :func:`estimate_cpu_seconds` says how long, for
  train.py to refuse it and run a small one.
* Memory: :func:`estimate_memory` sizes the replay buffer, the learner state
  and the rollouts from shapes alone (nothing is allocated), to compare with
  :func:`available_memory` (the device's free memory, or the host's on CPU) and
  to say how many envs or how large a buffer would fit. After compiling, XLA's
  own count of temporaries (:func:`compiled_temp_bytes`) refines it.

The functions take duck-typed run specs (``.env``, ``.ddpg``, ``.episode_length``,
``.has_obstacle``, ``.epochs``) and envs (the Fetch protocol).
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import math
import os
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from ddpg_jax import replay as replay_lib
from ddpg_jax.config import DDPGConfig

# MJX on a 2-core CPU, the Fetch scene with XLA's CPU fusion emitters off
# (mjx_fetch/xla_cpu.py): a vmapped step of n envs takes about
# CPU_STEP_SECONDS + n * CPU_STEP_SECONDS_PER_ENV in S1, S2 CPU_S2_SLOWDOWN
# times that. Fitted to S1 at 50 and 250 envs, 1,763 and 1,989 env-steps/s
# (2026-12-18, benchmarks/epoch_profile.py --preset paper), and S2 at 4 envs,
# ~400 (2026-12-16, one tiny run of train.py); the slowdown is eval.py's S2/S1
# ratio below (1504 / 1130). The epoch and the evaluation of S2 compile in
# 132 s together (2026-12-16, the two in parallel).
# Those were on 5 substeps of 0.008 s; a physics of more substeps costs in
# proportion (substep_ratio), as eval.py measured below.
CPU_STEP_SECONDS = 5.6e-3
CPU_STEP_SECONDS_PER_ENV = 4.7e-4
CPU_S2_SLOWDOWN = 1.33
CPU_COMPILE_SECONDS = 65.0
# eval.py on the same 2 cores, 1000 episodes in one chunk (2026-12-17, no JAX
# cache): S2 ran 1,130 env-steps/s after a 55.5 s compile, S1 1,504 after
# 37.6 s, both on 0.008 s x 5 (the default then). The slower, S2, prices any
# Fetch evaluation, scaled by the run's substeps: the S1 run on the scene
# file's 8 ran 705 env-steps/s (2026-12-18), 1100 x 5/8 = 688.
CPU_EVAL_ENV_STEPS_PER_S = 1100.0
CPU_RATES_SUBSTEPS = 5  # the physics steps per env step of every rate above
CPU_EVAL_COMPILE_SECONDS = 55.0
# The learner on the same 2 cores (2026-12-18, train.py --env point, 40
# updates an epoch): 13.2 s an epoch at batch 16384, 3.7 s at 4096, so about
# 20 us a sampled transition with the default (256, 256, 256) networks; other
# sizes scale with their multiply-adds. Small batches pay ~2 ms an update on
# top (6.1-7.8 ms an update of 256 in the paper preset's cycle, 2026-12-18,
# RESULTS.md). PointReach itself steps ~300k env steps/s (2048 envs, one
# update an epoch) and compiles in ~3 s.
CPU_UPDATE_SECONDS_PER_SAMPLE = 2.0e-5
CPU_UPDATE_OVERHEAD_SECONDS = 2.0e-3
CPU_POINT_ENV_STEPS_PER_S = 300_000.0
CPU_POINT_COMPILE_SECONDS = 3.0
# Share of the free memory a run may plan to use (XLA needs room of its own).
MEMORY_HEADROOM = 0.9
NO_ACCELERATOR = "No GPU/TPU found (JAX backend: cpu)"
# A run trained on a GPU that ships with the project: the CPU notice offers
# its evaluation, which shows a policy pick and place on this machine (1000
# episodes: 3 min 10 s on the 2 cores, 2026-12-18).
TRAINED_EXAMPLE = Path(__file__).resolve().parents[1] / "benchmarks/trained/s1-sparse-2048envs"
EXAMPLE_EPISODES = 1000


def env_steps_per_epoch(spec) -> tuple[int, int]:
    """(training env steps, evaluation env steps) of one epoch."""
    cfg, length = spec.ddpg, spec.episode_length
    return cfg.n_cycles * cfg.episodes_per_cycle * length, cfg.n_test_rollouts * length


def run_env_steps(spec, epochs: int | None = None) -> int:
    """Env steps, training and test, of ``epochs`` epochs (default: all of the run's)."""
    epochs = spec.epochs if epochs is None else epochs
    return epochs * sum(env_steps_per_epoch(spec))


def run_updates(spec, epochs: int | None = None) -> int:
    """Learner updates (each a batch of ``batch_size``) of ``epochs`` epochs."""
    epochs = spec.epochs if epochs is None else epochs
    return epochs * spec.ddpg.n_cycles * spec.ddpg.n_batches


def _network_macs(hidden) -> int:
    """Rough multiply-adds of one network pass (inputs and outputs of ~32 values)."""
    return sum(a * b for a, b in itertools.pairwise(hidden)) + 32 * sum(hidden)


def update_seconds(ddpg) -> float:
    """One learner update on this CPU (a batch of ``batch_size``)."""
    scale = _network_macs(ddpg.hidden_sizes) / _network_macs((256, 256, 256))
    return CPU_UPDATE_OVERHEAD_SECONDS + ddpg.batch_size * CPU_UPDATE_SECONDS_PER_SAMPLE * scale


def env_steps_per_s(spec, envs: int) -> float:
    """The run's env on this CPU, stepping ``envs`` envs at once (see CPU_STEP_SECONDS)."""
    if spec.env == "point":
        return CPU_POINT_ENV_STEPS_PER_S
    slowdown = (CPU_S2_SLOWDOWN if spec.has_obstacle else 1.0) * substep_ratio(spec)
    return envs / ((CPU_STEP_SECONDS + envs * CPU_STEP_SECONDS_PER_ENV) * slowdown)


def substep_ratio(spec) -> float:
    """A Fetch run's physics steps per env step over the CPU rates' (CPU_RATES_SUBSTEPS):
    the cost of its env step against the measured one's."""
    from mjx_fetch.config import EnvConfig  # mjx_fetch imports mujoco: only when asked

    return EnvConfig(**spec.env_config).n_substeps / CPU_RATES_SUBSTEPS


def _compile_seconds(spec) -> float:
    return CPU_POINT_COMPILE_SECONDS if spec.env == "point" else CPU_COMPILE_SECONDS


def estimate_cpu_seconds(spec, epochs: int | None = None) -> float:
    """Wall time of a run on this CPU: two compiles, the env steps (training at
    ``num_envs`` envs, the test episodes all at once) and the learner updates of
    ``epochs`` epochs (default: all of the run's)."""
    epochs = spec.epochs if epochs is None else epochs
    train, test = env_steps_per_epoch(spec)
    steps = epochs * (
        train / env_steps_per_s(spec, spec.ddpg.num_envs)
        + test / env_steps_per_s(spec, spec.ddpg.n_test_rollouts)
    )
    return (
        2 * _compile_seconds(spec) + steps + run_updates(spec, epochs) * update_seconds(spec.ddpg)
    )


def _cost_line(spec, epochs: int | None = None) -> str:
    """'N env steps and M updates of batch B: ~T' (two compiles included)."""
    return (
        f"{run_env_steps(spec, epochs):,} env steps and {run_updates(spec, epochs):,} updates "
        f"of batch {spec.ddpg.batch_size:,}: ~{duration(estimate_cpu_seconds(spec, epochs))}"
    )


def duration(seconds: float) -> str:
    if seconds < 120:
        return f"{seconds:.0f} s"
    if seconds < 2 * 3600:
        return f"{seconds / 60:.0f} min"
    if seconds < 10 * 3600:
        return f"{seconds / 3600:.1f} hours"
    return f"{seconds / 3600:,.0f} hours"


def count(n: int, noun: str) -> str:
    """'1 epoch', '4 epochs'."""
    return f"{n:,} {noun}{'' if n == 1 else 's'}"


def cpu_notice(spec, small=None, replaced=()) -> str:
    """The no-accelerator message; ``small``: the spec run instead, if any;
    ``replaced``: the flags given that it replaces, as "--num-envs 256"."""
    cfg = spec.ddpg
    lines = [
        f"{NO_ACCELERATOR}; on this CPU {_cpu_rates(spec)}:",
        f"  the requested run ({count(spec.epochs, 'epoch')} x {count(cfg.n_cycles, 'cycle')} x "
        f"{cfg.episodes_per_cycle} envs x {spec.episode_length} steps, plus "
        f"{cfg.n_test_rollouts} test episodes per epoch) is {_cost_line(spec)}.",
    ]
    if small is not None:
        scfg = small.ddpg
        lines += [
            "  Running a small configuration instead, to check the setup "
            f"(~{duration(estimate_cpu_seconds(small))}): {scfg.num_envs} envs, episodes of "
            f"{small.episode_length} steps, {small.epochs} epoch of {scfg.n_cycles} cycle, "
            f"{scfg.n_batches} batches of {scfg.batch_size}, {scfg.n_test_rollouts} test "
            "episodes."
            + (
                f" Its one epoch begins no --curriculum stage ({len(spec.curriculum)} requested)."
                if spec.curriculum
                else ""
            )
            + (f" It replaces the {', '.join(replaced)} given." if replaced else ""),
            "  Pass --allow-slow-cpu to run the requested configuration on CPU anyway.",
        ]
        if spec.env == "fetch" and (example := trained_example_text()):
            lines.append(example)
    return "\n".join(lines)


def _cpu_rates(spec) -> str:
    """'MJX runs ~R env-steps/s at N envs and an update of batch B takes ~T s' (this CPU's)."""
    envs = spec.ddpg.num_envs
    stepper = "PointReach steps" if spec.env == "point" else "MJX runs"
    return (
        f"{stepper} ~{env_steps_per_s(spec, envs):,.0f} env-steps/s at {envs:,} envs and an "
        f"update of batch {spec.ddpg.batch_size:,} takes ~{update_seconds(spec.ddpg):.2g} s"
    )


def trained_example_text(run_dir: Path = TRAINED_EXAMPLE) -> str | None:
    """The CPU notice's offer to evaluate the shipped trained run; None without it."""
    from ddpg_jax.spec import RunError, spec_from_config  # spec imports mjx_fetch

    path = run_dir / "config.json"
    try:
        spec = spec_from_config(json.loads(path.read_text()), path)
    except (OSError, ValueError, RunError):
        return None
    return (
        "  To see a policy trained on a GPU pick and place here, evaluate the one the "
        f"project ships: python eval.py --run {os.path.relpath(run_dir)} --episodes "
        f"{EXAMPLE_EPISODES} (~{duration(run_cpu_eval_seconds(spec, EXAMPLE_EPISODES))})."
    )


def cpu_resume_text(spec, epochs_left: int) -> str:
    """What resuming a run for ``epochs_left`` more epochs costs without an accelerator."""
    return (
        f"{NO_ACCELERATOR}: the {count(epochs_left, 'epoch')} left of this run "
        f"({spec.ddpg.num_envs} envs) are {_cost_line(spec, epochs_left)}, two compiles "
        f"included (on this CPU {_cpu_rates(spec)})"
    )


def eval_cost_steps(spec, episodes: int) -> float:
    """A Fetch run's evaluation of ``episodes`` episodes in env steps of the
    measured 5-substep physics: its own steps scaled by substep_ratio (the cost of a step)."""
    return episodes * spec.episode_length * substep_ratio(spec)


def run_cpu_eval_seconds(spec, episodes: int) -> float:
    """Wall time on this CPU of evaluating one Fetch run on ``episodes`` episodes,
    its compile included."""
    return estimate_cpu_eval_seconds(1, eval_cost_steps(spec, episodes))


def estimate_cpu_eval_seconds(runs: int, steps: float) -> float:
    """Wall time on this CPU of evaluating ``runs`` Fetch runs, ``steps`` env steps of
    the 5-substep physics in all (eval_cost_steps): one compile a run and the steps,
    at S2's measured rates."""
    return runs * CPU_EVAL_COMPILE_SECONDS + steps / CPU_EVAL_ENV_STEPS_PER_S


def cpu_eval_text(episodes: int, steps: int, runs: int, fewer: int, cost_steps: float) -> str:
    """What evaluating ``runs`` Fetch runs on ``episodes`` episodes (``steps`` env
    steps in all, ``cost_steps`` of them in 5-substep steps: eval_cost_steps)
    costs without an accelerator, and what ``fewer`` episodes would."""

    def cost(n):
        return duration(estimate_cpu_eval_seconds(runs, cost_steps * n / episodes))

    of_runs = f" for each of {runs} runs" if runs > 1 else ""
    rate = CPU_EVAL_ENV_STEPS_PER_S * steps / cost_steps
    return (
        f"{NO_ACCELERATOR}: {count(episodes, 'episode')}{of_runs} are {steps:,} env steps, "
        f"~{cost(episodes)} at ~{rate:,.0f} env-steps/s (~{CPU_EVAL_ENV_STEPS_PER_S:,.0f} on "
        f"{CPU_RATES_SUBSTEPS} substeps a step, fewer on more); pass --episodes "
        f"{fewer} (~{cost(fewer)}) for a smaller check, or --allow-slow-cpu to run them here"
    )


def tree_bytes(tree) -> int:
    """Bytes of a tree of arrays or ShapeDtypeStructs."""
    return sum(math.prod(x.shape) * np.dtype(x.dtype).itemsize for x in jax.tree.leaves(tree))


def size_text(num_bytes: float) -> str:
    if num_bytes < 2**30:
        return f"{num_bytes / 2**20:.1f} MB"
    return f"{num_bytes / 2**30:.2f} GB"


@dataclasses.dataclass(frozen=True)
class MemoryEstimate:
    """Device bytes a run needs, by part; ``per_env`` scales with the number of envs."""

    replay: int  # the HER buffer
    learner: int  # params, targets, optimiser states, normaliser
    per_env: int  # rollout of one env: trajectory, env states, normaliser sample
    updates: int  # one gradient update's batch and activations
    num_envs: int  # training envs per rollout
    eval_envs: int  # evaluation envs (all test episodes at once)
    bytes_per_episode: int
    episode_length: int

    @property
    def rollout_envs(self) -> int:
        return max(self.num_envs, self.eval_envs)

    @property
    def rollout(self) -> int:
        return self.per_env * self.rollout_envs

    @property
    def total(self) -> int:
        return self.replay + self.learner + self.rollout + self.updates

    def fits(self, available: int) -> bool:
        return self.total <= MEMORY_HEADROOM * available

    def max_envs(self, available: int) -> int:
        """Envs that fit beside this buffer."""
        room = MEMORY_HEADROOM * available - self.replay - self.learner - self.updates
        return max(int(room // self.per_env), 0)

    def max_buffer_transitions(self, available: int) -> int:
        """Buffer transitions that fit beside these rollouts."""
        room = MEMORY_HEADROOM * available - self.learner - self.updates - self.rollout
        return max(int(room // self.bytes_per_episode), 0) * self.episode_length


def estimate_memory(env, config: DDPGConfig, train_state_shapes) -> MemoryEstimate:
    """Sizes from shapes only: ``train_state_shapes`` is ``jax.eval_shape`` of the init."""
    spec = replay_lib.EpisodeSpec.from_env(env)
    length = env.episode_length
    env_state = jax.eval_shape(env.reset, jax.ShapeDtypeStruct((2,), jnp.uint32))
    # One recorded step: observation twice (s, s'), goals, action, reward, flags.
    per_step = 4 * (2 * env.observation_size + 3 * env.goal_size + env.action_size + 4)
    per_step += tree_bytes(spec.reward_info)
    # The scan stacks T records and the buffer insert copies them once more; env
    # states: the carry, the next state and the step's temporaries.
    per_env = 3 * length * per_step + 4 * tree_bytes(env_state)
    per_env += config.rollouts_per_cycle * length * per_step  # the normaliser's HER sample
    width = sum(config.hidden_sizes) + env.observation_size + env.goal_size + env.action_size + 1
    # The batch, and activations of actor, critic and their targets, forward + backward.
    updates = config.batch_size * (4 * per_step + 4 * 8 * width)
    return MemoryEstimate(
        replay=tree_bytes(train_state_shapes.replay),
        learner=tree_bytes(train_state_shapes.replace(replay=None)),
        per_env=per_env,
        updates=updates,
        num_envs=config.num_envs,
        eval_envs=config.n_test_rollouts,
        bytes_per_episode=replay_lib.bytes_per_episode(spec),
        episode_length=length,
    )


def available_memory() -> tuple[int | None, str]:
    """(free bytes, where): the default device's free memory, or the host's on CPU."""
    device = jax.devices()[0]
    try:
        stats = device.memory_stats()
    except Exception:  # backends without memory stats
        stats = None
    if stats and "bytes_limit" in stats:
        return int(stats["bytes_limit"]) - int(stats.get("bytes_in_use", 0)), str(device)
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024, "host memory"
    except OSError:
        pass
    try:
        return os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"), "host memory"
    except (ValueError, OSError, AttributeError):
        return None, "unknown memory"


def memory_summary(estimate: MemoryEstimate, available: int | None, where: str) -> str:
    capacity = estimate.replay // max(estimate.bytes_per_episode, 1)
    text = (
        f"memory: ~{size_text(estimate.total)} (replay buffer {size_text(estimate.replay)} for "
        f"{capacity:,} episodes, rollouts {size_text(estimate.rollout)} for "
        f"{estimate.rollout_envs:,} envs"
    )
    if available is not None:
        text += f"; {size_text(available)} free on {where}"
    return text + ")"


def memory_problem(estimate: MemoryEstimate, available: int | None, where: str) -> str | None:
    """None if the run fits, else a one-line message with what would fit."""
    if available is None or estimate.fits(available):
        return None
    return (
        f"the run needs ~{size_text(estimate.total)} but only {size_text(available)} is free on "
        f"{where} (replay buffer {size_text(estimate.replay)}, rollouts "
        f"{size_text(estimate.rollout)} for {estimate.rollout_envs:,} envs): with this buffer at "
        f"most {estimate.max_envs(available):,} envs fit (--num-envs, --eval-episodes); with "
        f"{estimate.rollout_envs:,} envs a buffer of at most "
        f"{estimate.max_buffer_transitions(available):,} transitions fits (--buffer-size)"
    )


def compiled_temp_bytes(compiled) -> int | None:
    """XLA's temporary bytes for a compiled function, where the backend reports them."""
    try:
        return int(compiled.memory_analysis().temp_size_in_bytes)
    except Exception:  # not every backend / version has memory_analysis
        return None
