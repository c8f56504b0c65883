"""Speed and parity of physics settings, side by side in one run.

For each variant (timestep x substeps, solver iterations) this measures
env-steps/s of a jitted random-action rollout (as env_throughput.py) and the
scripted-action parity with the Gymnasium reference (as tests/test_parity.py:
gripper < 1 cm, block < 2 cm while held) and the scripted expert's S1
success over ``--expert-episodes`` fresh episodes (the committed scene: 100%).
A variant is worth keeping only if it is faster and passes both: the parity
replay is short (2 placements, 50 steps), and a variant can pass it and still
lose grasps (iter3/ls6: parity ok, expert 85%; benchmarks/RESULTS.md).

    python benchmarks/physics_variants.py --envs 4096 --scenario s2
    python benchmarks/physics_variants.py --envs 16 --steps 20      # CPU smoke
"""

from __future__ import annotations

import argparse
import json
import os
import sys

import jax

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from benchmarks.env_throughput import measure_mjx  # noqa: E402
from benchmarks.expert_rates import mjx_rates  # noqa: E402
from mjx_fetch import EnvConfig, FetchPickAndPlace  # noqa: E402
from mjx_fetch.config import PHYSICS_VARIANTS  # noqa: E402
from mjx_fetch.parity import parity_errors, reference_expert_runs, replay_in_mjx  # noqa: E402

VARIANTS = PHYSICS_VARIANTS  # name -> EnvConfig overrides (mjx_fetch/config.py)
EXPERT_SUCCESS_MIN = 0.98  # the scripted expert's S1 success a variant must keep


def measure(
    name: str,
    overrides: dict,
    scenario: str,
    num_envs: int,
    steps: int,
    ref: dict,
    expert_episodes: int,
):
    speed = measure_mjx(scenario, num_envs, steps, repeats=1, **overrides)
    # Parity always on S1 (the reference has no obstacle), default episode length.
    s1 = FetchPickAndPlace(EnvConfig(scenario="s1", **overrides))
    mjx_obs = replay_in_mjx(
        jax.jit(jax.vmap(s1.reset_to)), jax.jit(jax.vmap(s1.step)), ref, jax.random.PRNGKey(0)
    )
    errors = parity_errors(ref, mjx_obs)
    parity_ok = errors["gripper_max"] < 0.01 and errors["block_held_max"] < 0.02
    expert = None
    if expert_episodes > 0:
        expert = mjx_rates(EnvConfig(scenario="s1", **overrides), expert_episodes, seed=0)[
            "success"
        ]
    return {
        "variant": name,
        "overrides": overrides,
        "substeps": speed["substeps"],
        "env_steps_per_s": speed["env_steps_per_s"],
        "compile_s": speed["compile_s"],
        **errors,
        "expert_s1_success": expert,
        "parity_ok": parity_ok,
        # the verdict: parity and, when measured, the expert's success
        "ok": parity_ok and (expert is None or expert >= EXPERT_SUCCESS_MIN),
    }


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--envs", type=int, default=4096)
    p.add_argument("--steps", type=int, default=100)
    p.add_argument("--scenario", default="s2", choices=["s1", "s2"])
    p.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=list(VARIANTS))
    p.add_argument(
        "--expert-episodes", type=int, default=256, help="scripted S1 episodes (0: skip)"
    )
    p.add_argument("--out")
    args = p.parse_args(argv)
    if args.envs < 1 or args.steps < 1 or args.expert_episodes < 0:
        p.error("--envs and --steps must be positive, --expert-episodes >= 0")
    ref = reference_expert_runs(steps=50)
    print(f"jax {jax.__version__} on {jax.devices()[0].device_kind}", flush=True)
    rows = []
    for name in args.variants:
        row = measure(
            name, VARIANTS[name], args.scenario, args.envs, args.steps, ref, args.expert_episodes
        )
        rows.append(row)
        print(rows[-1], flush=True)
    if args.out:
        with open(args.out, "w") as f:
            json.dump(rows, f, indent=1)
    print(
        f"\n| variant | substeps | {args.scenario} env-steps/s @ {args.envs} | gripper err mm "
        "| block err mm (held) | expert S1 success | verdict |"
    )
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        expert = "-" if r["expert_s1_success"] is None else f"{100 * r['expert_s1_success']:.1f}%"
        print(
            f"| {r['variant']} | {r['substeps']} | {r['env_steps_per_s']:,.0f} | "
            f"{1000 * r['gripper_max']:.1f} | {1000 * r['block_held_max']:.1f} | {expert} | "
            f"{'ok' if r['ok'] else 'FAIL'} |"
        )


if __name__ == "__main__":
    main()
