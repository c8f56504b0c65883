"""Several seeds in one program: what S learners cost against one.

For each S of --seeds, times ddpg_jax.training.make_seeds_train_epoch on S
stacked states (compiled once, best of --repeats calls) and reports the
seconds per cycle, the env steps per second of all seeds together, and the
speed-up over training the S seeds one after the other at the S = 1 speed.
S = 1 runs the same vmapped program on one seed, so the comparison is of one
program with itself at different widths. A result is written (to --out) and
printed after each S, so a run cut short keeps what it measured.

    python benchmarks/seeds_throughput.py --scenario s2 --num-envs 2048 --n-batches 2000 \\
        --n-cycles 1 --seeds 1 3
    python benchmarks/seeds_throughput.py --num-envs 4 --steps 5 --n-batches 3 \\
        --batch-size 16 --buffer-size 400 --n-cycles 1 --repeats 1 --seeds 1 2   # CPU smoke
"""

from __future__ import annotations

import os
import sys
import time

import jax

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from benchmarks.epoch_profile import configs, parser, time_donating_epoch, write_json  # noqa: E402
from ddpg_jax.training import init_seeds_train_state, make_seeds_train_epoch  # noqa: E402
from mjx_fetch import FetchPickAndPlace  # noqa: E402


def time_seeds(env, config, num_seeds: int, repeats: int) -> dict:
    """Compile seconds and best seconds per cycle of the S-seed epoch."""
    train_epoch = make_seeds_train_epoch(env, config, donate=True)
    keys = jax.random.split(jax.random.PRNGKey(0), num_seeds)
    states = init_seeds_train_state(keys, env, config)
    compile_s, cycle_s = time_donating_epoch(train_epoch, states, config.n_cycles, repeats)
    return {"seeds": num_seeds, "compile_s": compile_s, "cycle_s": cycle_s}


def summarise(rows: list[dict], env_steps_per_cycle: int) -> list[dict]:
    """Adds each row's env-steps/s over all seeds and its speed-up over S runs of S = 1."""
    base = next((r["cycle_s"] for r in rows if r["seeds"] == 1), None)
    for r in rows:
        r["env_steps_per_s"] = r["seeds"] * env_steps_per_cycle / r["cycle_s"]
        r["speedup"] = float("nan") if base is None else r["seeds"] * base / r["cycle_s"]
    return rows


def print_table(result: dict) -> None:
    print(
        f"\n{result['device']}, {result['scenario']}, {result['num_envs']} envs per seed, "
        f"{result['n_batches']} updates of batch {result['batch_size']} per cycle"
    )
    print("| seeds | compile s | s per cycle | env-steps/s, all seeds | speed-up over one by one |")
    print("|---|---|---|---|---|")
    for r in result["rows"]:
        print(
            f"| {r['seeds']} | {r['compile_s']:.1f} | {r['cycle_s']:.3f} | "
            f"{r['env_steps_per_s']:,.0f} | {r['speedup']:.2f}x |"
        )


def main(argv=None):
    p = parser(__doc__)
    p.add_argument("--repeats", type=int, default=2)
    p.add_argument("--seeds", type=int, nargs="+", default=[1, 3], help="seed counts to time")
    args = p.parse_args(argv)
    if args.repeats < 1:
        p.error("--repeats must be positive")
    if any(s < 1 for s in args.seeds):
        p.error("--seeds must be positive")
    env_config, config = configs(p, args)
    env = FetchPickAndPlace(env_config)
    result = {
        "device": jax.devices()[0].device_kind,
        "scenario": env_config.scenario,
        "num_envs": config.num_envs,
        "n_batches": config.n_batches,
        "batch_size": config.batch_size,
        "rows": [],
    }
    start = time.perf_counter()
    for num_seeds in sorted(set(args.seeds)):
        row = time_seeds(env, config, num_seeds, args.repeats)
        result["rows"].append(row)
        summarise(result["rows"], config.num_envs * env.episode_length)
        print(f"[{time.perf_counter() - start:6.1f} s] {num_seeds} seeds: {row}", flush=True)
        if args.out:
            write_json(result, args.out)
    print_table(result)


if __name__ == "__main__":
    main()
