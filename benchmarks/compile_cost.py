"""Where train.py's compile time goes: tracing, lowering, XLA's compile.

train.py's "compiled in" covers all three stages for its two programs, the
training epoch and the evaluation (ddpg_jax.run.programs). The
persistent compilation cache (--jax-cache-dir) skips only XLA's compile, so
a resumed piece still pays for tracing and lowering. This script times each
stage of each program, one after the other, with the cache off.

    python benchmarks/compile_cost.py --scenario s2 --num-envs 2048
    python benchmarks/compile_cost.py --scenario s2 --num-envs 8 --n-batches 2 \\
        --batch-size 32 --buffer-size 8000 --n-cycles 1                       # CPU
"""

from __future__ import annotations

import os
import sys
import time

import jax

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from benchmarks.epoch_profile import configs, parser, report  # noqa: E402
from ddpg_jax.run import programs  # noqa: E402
from ddpg_jax.training import init_train_state  # noqa: E402
from mjx_fetch import FetchPickAndPlace  # noqa: E402

STAGES = ("trace_s", "lower_s", "compile_s")


def stage_times(jitted, *args) -> tuple[dict, object]:
    """({trace_s, lower_s, compile_s}, the compiled executable) of ``jitted`` at ``args``."""
    start = time.perf_counter()
    traced = jitted.trace(*args)
    traced_at = time.perf_counter()
    lowered = traced.lower()
    lowered_at = time.perf_counter()
    compiled = lowered.compile()
    done = time.perf_counter()
    times = {"trace_s": traced_at - start, "lower_s": lowered_at - traced_at}
    return {**times, "compile_s": done - lowered_at}, compiled


def measure(env, config) -> dict:
    """Stage times of the training epoch, then of the evaluation, as train.py builds them."""
    ts = init_train_state(jax.random.PRNGKey(0), env, config)
    names = ("train_epoch", "evaluate")
    pairs = zip(names, programs(env, config, ts), strict=True)
    return {name: stage_times(function, *args)[0] for name, (function, args) in pairs}


def print_table(result: dict) -> None:
    print(f"\n{result['device']}, {result['scenario']}, {result['num_envs']} envs")
    print("| program | trace s | lower s | XLA compile s | all s |")
    print("|---|---|---|---|---|")
    for name in ("train_epoch", "evaluate"):
        t = result[name]
        cells = " | ".join(f"{t[k]:.1f}" for k in STAGES)
        print(f"| {name} | {cells} | {sum(t[k] for k in STAGES):.1f} |")


def main(argv=None):
    p = parser(__doc__)
    args = p.parse_args(argv)
    env_config, config = configs(p, args)
    jax.config.update("jax_enable_compilation_cache", False)  # XLA's compile measured, not loaded
    result = {
        "device": jax.devices()[0].device_kind,
        "scenario": env_config.scenario,
        "num_envs": config.num_envs,
        **measure(FetchPickAndPlace(env_config), config),
    }
    report(result, args.out, print_table)


if __name__ == "__main__":
    main()
