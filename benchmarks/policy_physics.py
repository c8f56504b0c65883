"""A trained policy on other env settings: how much does its success depend on them?

Evaluates a run's last checkpoint on the same env with other physics
settings: other timesteps (substeps = control dt / timestep) or the named
variants of physics_variants.py (timestep and solver iterations); or, for an
S2 run, with other obstacle spawn clearances (EnvConfig.obstacle_clearance).
The same fresh episodes for each.

    python benchmarks/policy_physics.py --run benchmarks/trained/s1-sparse-2048envs \
        --timesteps 0.005 0.008 --episodes 256
    python benchmarks/policy_physics.py --run benchmarks/trained/s1-sparse-2048envs \
        --variants xml iter3/ls6 --episodes 256
    python benchmarks/policy_physics.py --run benchmarks/trained/s2-sparse-penalty1-2048envs \
        --clearances 0 0.03 --episodes 512
"""

from __future__ import annotations

import argparse
import json
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
import mjx_fetch  # noqa: E402, F401  (XLA's CPU flags, before JAX starts)
from ddpg_jax import trained  # noqa: E402
from ddpg_jax.evaluation import evaluate_policy  # noqa: E402
from ddpg_jax.spec import RunError  # noqa: E402
from mjx_fetch.config import PHYSICS_VARIANTS as VARIANTS  # noqa: E402


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--run", required=True, help="a run directory with a checkpoint")
    which = p.add_mutually_exclusive_group()
    which.add_argument("--timesteps", type=float, nargs="+")
    which.add_argument(
        "--variants", nargs="+", choices=list(VARIANTS), help="physics_variants.py's variants"
    )
    which.add_argument(
        "--clearances", type=float, nargs="+", help="S2: obstacle spawn clearances (m)"
    )
    p.add_argument("--episodes", type=int, default=256)
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)
    if args.variants:
        settings = [(name, VARIANTS[name]) for name in args.variants]
    elif args.clearances:
        settings = [(f"clearance {c}", {"obstacle_clearance": c}) for c in args.clearances]
    else:
        settings = [(f"timestep {t}", {"timestep": t}) for t in args.timesteps or (0.005, 0.008)]
    if args.episodes < 1 or any(t <= 0 for t in args.timesteps or ()):
        p.error("--episodes and --timesteps must be positive")
    if any(c < 0 for c in args.clearances or ()):
        p.error("--clearances must be >= 0")
    try:
        policy = trained.load_policy(args.run)
    except RunError as e:
        p.error(str(e))
    if args.clearances and not policy.spec.has_obstacle:
        p.error(f"--clearances: {args.run} is an S1 run, without an obstacle")
    rows = []
    for name, overrides in settings:
        variant = policy.with_env_config(**overrides)
        r = evaluate_policy(variant, args.episodes, seed=args.seed)
        rows.append(
            {
                "physics": name,
                "overrides": overrides,
                "substeps": variant.env.n_substeps,
                "success_percent": r["success"]["percent"],
                "success_ci95": r["success"]["ci95"],
                "collision_percent": r["collision"]["percent"] if r["collision"] else None,
                "mean_final_distance": r["mean_final_distance"],
                "eval_seconds": round(r["eval_seconds"], 1),
                "compile_seconds": round(r["compile_seconds"], 1),
            }
        )
        print(json.dumps(rows[-1]), flush=True)
    print(
        "\n| setting | substeps | episodes | success % [95% CI] | collision % "
        "| mean final distance (m) | unroll s |"
    )
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        lo, hi = r["success_ci95"]
        collision = "-" if r["collision_percent"] is None else f"{r['collision_percent']:.1f}"
        print(
            f"| {r['physics']} | {r['substeps']} | {args.episodes} | {r['success_percent']:.1f} "
            f"[{lo:.1f}, {hi:.1f}] | {collision} | {r['mean_final_distance']:.4f} "
            f"| {r['eval_seconds']} |"
        )


if __name__ == "__main__":
    main()
