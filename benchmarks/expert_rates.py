"""Success and collision rates of the scripted expert, MJX and reference.

    python benchmarks/expert_rates.py --episodes 4096 --reference-episodes 300
    python benchmarks/expert_rates.py --timestep 0.008 --reference-episodes 0   # a physics variant
    python benchmarks/expert_rates.py --variant iter3/ls6 --reference-episodes 0  # a named one

MJX: one jitted, vmapped rollout of the expert per scenario. Reference:
the same expert (closed loop on its own observations) on Gymnasium-Robotics
FetchPickAndPlace-v4 with T = 100, S1 only (it has no obstacle), spread over
worker processes.
"""

from __future__ import annotations

import argparse
import itertools
import json
import multiprocessing
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor

import jax
import jax.numpy as jnp
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from ddpg_jax.evaluation import unroll  # noqa: E402
from mjx_fetch import EnvConfig, FetchPickAndPlace, expert_action  # noqa: E402
from mjx_fetch.config import PHYSICS_VARIANTS as VARIANTS  # noqa: E402


def expert_controller(env: FetchPickAndPlace):
    """The scripted expert as a batched ``act(obs)`` for ``evaluation.unroll``."""
    return lambda obs: expert_action(obs["observation"], obs["desired_goal"], env.action_size)


def make_expert_rollout(env: FetchPickAndPlace, num_envs: int):
    index = jnp.arange(num_envs)
    return jax.jit(lambda key: unroll(env, expert_controller(env), key, index)[0].metrics)


def mjx_rates(config: EnvConfig, episodes: int, seed: int) -> dict:
    env = FetchPickAndPlace(config)
    t0 = time.perf_counter()
    m = jax.device_get(make_expert_rollout(env, episodes)(jax.random.PRNGKey(seed)))
    return {
        "backend": "mjx",
        "scenario": config.scenario,
        "episodes": episodes,
        "success": float(np.mean(m["is_success"])),
        "collided": float(np.mean(m["collided"])),
        "failed_to_reach": float(np.mean(m["failed_to_reach"])),
        "unstable": float(np.mean(m["physics_unstable"])),
        "seconds": round(time.perf_counter() - t0, 1),
    }


def _reference_chunk(args) -> list[float]:
    seed, n = args
    jax.config.update("jax_platforms", "cpu")  # workers must not grab the GPU
    from mjx_fetch.reference import make_reference_env

    env = make_reference_env(episode_length=100)
    act = jax.jit(expert_action)
    out = []
    for i in range(n):
        obs, _ = env.reset(seed=seed * 100_000 + i)
        info = {}
        for _ in range(100):
            a = np.asarray(act(obs["observation"], obs["desired_goal"]))
            obs, _, _, _, info = env.step(a)
        out.append(float(info["is_success"]))
    return out


def reference_rate(episodes: int, workers: int) -> dict:
    chunks = [(w, len(part)) for w, part in enumerate(np.array_split(np.arange(episodes), workers))]
    t0 = time.perf_counter()
    # spawn, not fork: the parent has a running JAX runtime.
    with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        results = [x for chunk in pool.map(_reference_chunk, chunks) for x in chunk]
    return {
        "backend": "gymnasium",
        "scenario": "s1",
        "episodes": episodes,
        "success": float(np.mean(results)),
        "seconds": round(time.perf_counter() - t0, 1),
    }


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--episodes", type=int, default=4096)
    p.add_argument("--reference-episodes", type=int, default=300, help="0 skips the reference")
    p.add_argument("--workers", type=int, default=os.cpu_count())
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--obstacle-z",
        type=float,
        nargs=2,
        action="append",
        help="S2 obstacle height range(s) to try (repeatable)",
    )
    p.add_argument(
        "--obstacle-radius",
        type=float,
        nargs="+",
        default=[None],
        help="S2 obstacle radii to try with each height range",
    )
    p.add_argument(
        "--obstacle-clearance",
        type=float,
        nargs="+",
        default=[EnvConfig.obstacle_clearance],
        help="S2 spawn clearances (EnvConfig.obstacle_clearance, m) to try with each of the above",
    )
    p.add_argument(
        "--obstacle-block-clearance",
        type=float,
        nargs="+",
        default=[EnvConfig.obstacle_block_clearance],
        help="S2 spawn clearances from the block (EnvConfig.obstacle_block_clearance, m) to try "
        "with each of the above",
    )
    p.add_argument(
        "--timestep", type=float, help="physics timestep override (s), as EnvConfig.timestep"
    )
    p.add_argument(
        "--variant",
        choices=list(VARIANTS),
        help="physics_variants.py's named physics settings (with --timestep: that timestep wins)",
    )
    p.add_argument("--skip-s1", action="store_true")
    p.add_argument("--out")
    args = p.parse_args(argv)
    physics = dict(VARIANTS[args.variant]) if args.variant else {}
    if args.timestep is not None:
        physics["timestep"] = args.timestep
    rows = []
    if not args.skip_s1:
        rows.append(mjx_rates(EnvConfig(scenario="s1", **physics), args.episodes, args.seed))
        print(rows[-1], flush=True)
    s2_settings = itertools.product(
        args.obstacle_z or [EnvConfig.obstacle_z_range],
        args.obstacle_radius,
        args.obstacle_clearance,
        args.obstacle_block_clearance,
    )
    for z, radius, clearance, block_clearance in s2_settings:
        cfg = EnvConfig(
            scenario="s2",
            obstacle_z_range=tuple(z),
            obstacle_radius=radius,
            obstacle_clearance=clearance,
            obstacle_block_clearance=block_clearance,
            **physics,
        )
        row = mjx_rates(cfg, args.episodes, args.seed)
        row.update(
            obstacle_z=cfg.obstacle_z_range,
            radius=radius,
            clearance=clearance,
            block_clearance=block_clearance,
        )
        rows.append(row)
        print(rows[-1], flush=True)
    if args.reference_episodes > 0:
        rows.append(reference_rate(args.reference_episodes, args.workers))
        print(rows[-1], flush=True)
    if args.out:
        with open(args.out, "w") as f:
            json.dump(rows, f, indent=1)
    print("\n| backend | scenario | episodes | success % | collided % | failed % |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        col = f"{100 * r['collided']:.1f}" if "collided" in r else "-"
        fail = f"{100 * r['failed_to_reach']:.1f}" if "failed_to_reach" in r else "-"
        extra = (
            f" (z {r['obstacle_z']}, r {r['radius']}, clearance {r['clearance']}, "
            f"block clearance {r['block_clearance']})"
            if "obstacle_z" in r
            else ""
        )
        print(
            f"| {r['backend']} | {r['scenario']}{extra} | {r['episodes']} | "
            f"{100 * r['success']:.1f} | {col} | {fail} |"
        )


if __name__ == "__main__":
    main()
