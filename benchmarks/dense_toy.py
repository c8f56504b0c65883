"""Sparse against dense reward on a 2-D carry task, in minutes on a CPU.

On Fetch the dense reward (eq. 2) trained nothing in 3-4 GPU minutes, where
the sparse one reached 99% (README, Results). ddpg_jax.point_env.PointCarry
keeps what the two tasks share: the goal is for a block, the agent must
first get to it, and the dense reward -‖block − goal‖ says nothing about
that approach. This script trains the project's DDPG + HER on it with either
reward, its seeds side by side in one program
(training.make_seeds_train_epoch), and prints test success every
``--eval-every`` epochs, so that a knob (``--gamma``, ``--n-batches``,
``--batch-size``, ...) can be tried on the dense reward here before it
costs GPU time on Fetch (``--polyak`` and ``--target-update-every`` set how
fast the target networks follow; ``--episode-length`` sets T, ``--grip``
adds a grasp by a threshold, ``--fingers`` one by Fetch-like fingers).

    python benchmarks/dense_toy.py                                   # ~3 min on 2 cores
    python benchmarks/dense_toy.py --reward dense --n-batches 80     # twice the updates
    python benchmarks/dense_toy.py --reward dense --gamma 0.9 --out dense_g09.json
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from ddpg_jax.point_env import TOY_CONFIG, PointCarry  # noqa: E402
from ddpg_jax.training import (  # noqa: E402
    init_seeds_train_state,
    make_evaluate,
    make_seeds_train_epoch,
)

# The learning test's settings with 64 envs and 40 updates a cycle: the smallest
# budget at which sparse reliably learns PointCarry.
BASE = dataclasses.replace(TOY_CONFIG, num_envs=64, n_batches=40, replay_strategy="future")
# One-step reward ranges, for the critic's target clip (as ddpg_jax.spec.reward_bounds for Fetch).
BOUNDS = {
    "sparse": {"reward_min": -1.0, "reward_max": 0.0},
    "dense": {"reward_min": None, "reward_max": 0.0},
}


def train(
    reward: str,
    seeds: list[int],
    epochs: int,
    eval_every: int,
    overrides: dict,
    episode_length: int,
    grasp: dict | None = None,
) -> list[dict]:
    """The seeds' runs, trained side by side in one program (training.make_seeds_train_epoch).

    Returns one {reward, seed, epochs: [...], success: [...], seconds} per
    seed; ``seconds`` is the wall-clock of all of them together. Each seed
    computes its single-seed run from PRNGKey(seed), rounded differently, so
    the two drift apart over training as two builds of one run do. ``grasp``:
    PointCarry's grip_threshold or finger_speed.
    """
    env = PointCarry(reward, episode_length=episode_length, **(grasp or {}))
    config = dataclasses.replace(BASE, **BOUNDS[reward], **overrides)
    keys = jnp.stack([jax.random.PRNGKey(seed) for seed in seeds])
    states = init_seeds_train_state(keys, env, config)
    train_epoch = make_seeds_train_epoch(env, config)
    evaluate = jax.jit(jax.vmap(make_evaluate(env, config), in_axes=(0, 0, None)))
    start = time.perf_counter()
    at, success = [], []
    for epoch in range(1, epochs + 1):
        states, _ = train_epoch(states)
        if epoch % eval_every == 0 or epoch == epochs:
            metrics = evaluate(
                states.actor_params, states.normalizer, jax.random.PRNGKey(10_000 + epoch)
            )
            at.append(epoch)
            success.append([float(v) for v in metrics["is_success"]])
            cells = ", ".join(f"{v:.3f}" for v in success[-1])
            print(f"  {reward} seeds {seeds} epoch {epoch}: test success {cells}", flush=True)
    seconds = time.perf_counter() - start
    return [
        {
            "reward": reward,
            "seed": seed,
            "epochs": at,
            "success": [row[i] for row in success],
            "seconds": seconds,
        }
        for i, seed in enumerate(seeds)
    ]


def table(runs: list[dict]) -> str:
    """Markdown: one row per run, then each reward's mean, test success % at each evaluated epoch."""
    epochs = runs[0]["epochs"]
    lines = [
        "| reward | seed | " + " | ".join(f"epoch {e}" for e in epochs) + " |",
        "|---|---|" + "---|" * len(epochs),
    ]
    for run in runs:
        cells = " | ".join(f"{100 * s:.1f}" for s in run["success"])
        lines.append(f"| {run['reward']} | {run['seed']} | {cells} |")
    for reward in dict.fromkeys(run["reward"] for run in runs):
        mean = np.mean([run["success"] for run in runs if run["reward"] == reward], axis=0)
        lines.append(f"| {reward} | mean | " + " | ".join(f"{100 * m:.1f}" for m in mean) + " |")
    return "\n".join(lines)


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--reward", choices=("sparse", "dense"), action="append", help="default: both")
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    p.add_argument("--epochs", type=int, default=60)
    p.add_argument("--eval-every", type=int, default=10)
    p.add_argument("--num-envs", type=int, default=BASE.num_envs)
    p.add_argument("--n-batches", type=int, default=BASE.n_batches, help="updates per cycle")
    p.add_argument("--batch-size", type=int, default=BASE.batch_size, help="transitions per update")
    p.add_argument("--episode-length", type=int, default=32, help="T, steps per episode")
    p.add_argument(
        "--grip",
        type=float,
        default=None,
        help="add a grasp: the block is held only while a third action exceeds this",
    )
    p.add_argument(
        "--fingers",
        type=float,
        default=None,
        metavar="SPEED",
        help="add a grasp by fingers that a third action opens and closes at this speed "
        "(Fetch's scale: about 5-12); the block is caught by closing them around it",
    )
    p.add_argument("--gamma", type=float, default=None, help="default: 1 - 1/T")
    p.add_argument(
        "--polyak", type=float, default=BASE.polyak, help="target <- polyak·target + ..."
    )
    p.add_argument(
        "--action-l2",
        type=float,
        default=BASE.action_l2,
        help="weight of mean(μ(s)²) in the actor loss",
    )
    p.add_argument(
        "--target-update-every",
        type=int,
        default=None,
        help="updates between polyak steps; default: one a cycle",
    )
    p.add_argument("--out", help="write the runs as JSON here")
    return p


def main(argv=None) -> int:
    p = parser()
    args = p.parse_args(argv)
    if args.epochs < 1 or args.eval_every < 1 or args.episode_length < 2:
        p.error("--epochs and --eval-every must be at least 1, --episode-length at least 2")
    if len(set(args.seeds)) != len(args.seeds):
        p.error("--seeds must be distinct")
    grasp = {"grip_threshold": args.grip, "finger_speed": args.fingers}
    try:
        PointCarry(**grasp)  # the env names a bad threshold or speed, or both given
    except ValueError as e:
        p.error(f"--grip/--fingers: {e}")
    overrides = {
        "num_envs": args.num_envs,
        "n_batches": args.n_batches,
        "batch_size": args.batch_size,
        "gamma": args.gamma,
        "polyak": args.polyak,
        "action_l2": args.action_l2,
        "target_update_every": args.target_update_every,
    }
    try:  # DDPGConfig names a bad value, or a buffer one cycle does not fit
        dataclasses.replace(BASE, **overrides).capacity_episodes(args.episode_length)
    except ValueError as e:
        p.error(str(e))
    runs = []
    for reward in args.reward or ["sparse", "dense"]:
        runs += train(
            reward,
            args.seeds,
            args.epochs,
            args.eval_every,
            overrides,
            args.episode_length,
            grasp,
        )
        if args.out:  # after each reward, so that an interrupted sweep keeps what it finished
            settings = {
                **overrides,
                "epochs": args.epochs,
                "episode_length": args.episode_length,
                "grip": args.grip,
                "fingers": args.fingers,
            }
            with open(args.out, "w") as f:
                json.dump({"settings": settings, "runs": runs}, f, indent=1)
    every = args.target_update_every or args.n_batches
    print(
        f"\nPointCarry (T = {args.episode_length}, grip {args.grip}, fingers {args.fingers}), "
        f"{args.num_envs} envs, "
        f"{args.n_batches} updates of {args.batch_size} a cycle, gamma {args.gamma}, "
        f"polyak {args.polyak} every {every} updates"
    )
    print(table(runs))
    return 0


if __name__ == "__main__":
    sys.exit(main())
