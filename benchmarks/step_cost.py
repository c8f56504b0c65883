"""What one control step costs, device-independently: contacts, constraint
rows and XLA's cost analysis (flops, bytes) of the jitted, vmapped step.

    python benchmarks/step_cost.py [--envs 4096] [--xml OTHER.xml] [--variant contacts12]

XLA counts a loop body once, so the flops and bytes are those of one physics
substep plus the step's own work, per env. The contacts that MJX computes
every substep (active or not) set the solver's size: fewer contact rows,
less work. Use it to compare scene changes before timing them on a GPU.
"""

from __future__ import annotations

import argparse
import os
import sys

import jax
import jax.numpy as jnp
from mujoco import mjx

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from mjx_fetch import EnvConfig, FetchPickAndPlace  # noqa: E402
from mjx_fetch.config import PHYSICS_VARIANTS  # noqa: E402


def step_cost(env: FetchPickAndPlace, num_envs: int) -> dict:
    keys = jax.random.split(jax.random.PRNGKey(0), num_envs)
    state = jax.eval_shape(jax.vmap(env.reset), keys)
    action = jax.ShapeDtypeStruct((num_envs, env.action_size), jnp.float32)
    compiled = jax.jit(jax.vmap(env.step)).lower(state, action).compile()
    analysis = compiled.cost_analysis()
    analysis = analysis[0] if isinstance(analysis, list) else analysis
    data = mjx.make_data(env.mjx_model)
    return {
        "contacts": int(data._impl.contact.dist.shape[0]),
        "constraint_rows": int(data._impl.efc_J.shape[0]),
        "flops_per_env": analysis.get("flops", 0.0) / num_envs,
        "bytes_per_env": analysis.get("bytes accessed", 0.0) / num_envs,
    }


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--envs", type=int, default=4096)
    p.add_argument("--xml", help="another scene file (default: the project's)")
    p.add_argument(
        "--variant",
        choices=list(PHYSICS_VARIANTS),
        help="a named physics variant (mjx_fetch/config.py) [EnvConfig's defaults]",
    )
    args = p.parse_args(argv)
    overrides = PHYSICS_VARIANTS[args.variant] if args.variant else {}
    print(
        "| scenario | contacts | constraint rows | flops / env / substep | bytes / env / substep |"
    )
    print("|---|---|---|---|---|")
    for scenario in ("s1", "s2"):
        env = FetchPickAndPlace(EnvConfig(scenario=scenario, **overrides), xml_path=args.xml)
        c = step_cost(env, args.envs)
        print(
            f"| {scenario} | {c['contacts']} | {c['constraint_rows']} | "
            f"{c['flops_per_env']:,.0f} | {c['bytes_per_env']:,.0f} |",
            flush=True,
        )


if __name__ == "__main__":
    main()
