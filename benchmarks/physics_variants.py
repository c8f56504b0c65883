"""Speed and parity of physics settings, side by side in one run.

For each variant (timestep x substeps, solver iterations) this measures
env-steps/s of a jitted random-action rollout (as env_throughput.py) and the
scripted-action parity with the Gymnasium reference (as tests/test_parity.py:
gripper < 1 cm, block < 2 cm while held). A variant is worth keeping only if
it is faster and still passes parity.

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
from mjx_fetch import EnvConfig, FetchPickAndPlace  # noqa: E402
from mjx_fetch.parity import parity_errors, reference_expert_runs, replay_in_mjx  # noqa: E402

# name -> EnvConfig overrides. "xml" is the scene as committed.
VARIANTS = {
    "xml": {},
    "dt0.01x4": {"timestep": 0.01},
    "iter2/4": {"solver_iterations": 2, "solver_ls_iterations": 4},
    "dt0.01x4,iter2/4": {"timestep": 0.01, "solver_iterations": 2, "solver_ls_iterations": 4},
    "dt0.008x5": {"timestep": 0.008},
    # Fewer Newton line-search steps or iterations: the solver is about half a
    # substep (benchmarks/stage_cost.py).
    "iter4/ls4": {"solver_ls_iterations": 4},
    "iter3/ls6": {"solver_iterations": 3, "solver_ls_iterations": 6},
    "dt0.008x5,iter4/ls4": {"timestep": 0.008, "solver_ls_iterations": 4},
}


def measure(name: str, overrides: dict, scenario: str, num_envs: int, steps: int, ref: dict):
    speed = measure_mjx(scenario, num_envs, steps, repeats=1, **overrides)
    # Parity always on S1 (the reference has no obstacle), default episode length.
    s1 = FetchPickAndPlace(EnvConfig(scenario="s1", **overrides))
    mjx_obs = replay_in_mjx(
        jax.jit(jax.vmap(s1.reset_to)), jax.jit(jax.vmap(s1.step)), ref, jax.random.PRNGKey(0)
    )
    errors = parity_errors(ref, mjx_obs)
    ok = errors["gripper_max"] < 0.01 and errors["block_held_max"] < 0.02
    return {
        "variant": name,
        "overrides": overrides,
        "substeps": speed["substeps"],
        "env_steps_per_s": speed["env_steps_per_s"],
        "compile_s": speed["compile_s"],
        **errors,
        "parity_ok": ok,
    }


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--envs", type=int, default=4096)
    p.add_argument("--steps", type=int, default=100)
    p.add_argument("--scenario", default="s2", choices=["s1", "s2"])
    p.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=list(VARIANTS))
    p.add_argument("--out")
    args = p.parse_args(argv)
    if args.envs < 1 or args.steps < 1:
        p.error("--envs and --steps must be positive")
    ref = reference_expert_runs(steps=50)
    print(f"jax {jax.__version__} on {jax.devices()[0].device_kind}", flush=True)
    rows = []
    for name in args.variants:
        rows.append(measure(name, VARIANTS[name], args.scenario, args.envs, args.steps, ref))
        print(rows[-1], flush=True)
    if args.out:
        with open(args.out, "w") as f:
            json.dump(rows, f, indent=1)
    print(
        f"\n| variant | substeps | {args.scenario} env-steps/s @ {args.envs} | gripper err mm "
        "| block err mm (held) | parity |"
    )
    print("|---|---|---|---|---|---|")
    for r in rows:
        print(
            f"| {r['variant']} | {r['substeps']} | {r['env_steps_per_s']:,.0f} | "
            f"{1000 * r['gripper_max']:.1f} | {1000 * r['block_held_max']:.1f} | "
            f"{'ok' if r['parity_ok'] else 'FAIL'} |"
        )


if __name__ == "__main__":
    main()
