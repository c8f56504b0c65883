"""How many S2 episodes collide, or have their block pushed, in their first
steps under the zero action.

    python benchmarks/spawn_contacts.py --clearances 0 0.03 0.05 --episodes 1024
    python benchmarks/spawn_contacts.py --clearances 0.03 --block-clearances 0 0.03

For each pair of ``EnvConfig.obstacle_clearance`` (grip site) and
``obstacle_block_clearance`` (block) it resets fresh S2 episodes on the
default physics (episode i from ``fold_in(PRNGKey(seed), i)``, the same
episodes for every pair) and steps the zero action for ``--steps``
control steps. It reports the share of episodes collided after each step,
the spawn's R_o (grip site to the obstacle's surface), and the share whose
block has moved over 1 cm by the last step: under the zero action only the
obstacle moves it, a push no policy could have stopped. The collision flag
checks every substep, so a contact present at the first substep of step 1 is
latched whatever the action: the share collided after step 1 is close to a
floor under any policy's collision rate (a contact the moving obstacle makes
later in that step might be dodged).
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
import mjx_fetch  # noqa: E402, F401  (XLA's CPU flags, before JAX starts)

BLOCK_MOVED = 0.01  # m: the block pushed, not settling


def summarise(collided, spawn_r_o, block) -> dict:
    """collided: (steps + 1, E), the latched flag from reset on; spawn_r_o: (E,) in m;
    block: (steps + 1, E, 3), its position from reset on."""
    collided, spawn_r_o, block = np.asarray(collided) > 0, np.asarray(spawn_r_o), np.asarray(block)
    moved = np.linalg.norm(block[-1] - block[0], axis=-1)
    return {
        "episodes": int(collided.shape[1]),
        "collided_after_step": [float(c) for c in collided[1:].mean(axis=1)],
        "spawn_r_o_at_most_0": float(np.mean(spawn_r_o <= 0)),
        "spawn_r_o_below_0.02": float(np.mean(spawn_r_o < 0.02)),
        "block_moved_over_1cm": float(np.mean(moved > BLOCK_MOVED)),
    }


def zero_controller(env):
    """The zero action as a batched ``act(obs)`` for ``evaluation.unroll``."""
    import jax.numpy as jnp

    return lambda obs: jnp.zeros((obs["observation"].shape[0], env.action_size))


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--clearances", type=float, nargs="+", default=[0.0, 0.03, 0.05])
    p.add_argument(
        "--block-clearances",
        type=float,
        nargs="+",
        default=[0.0],
        help="EnvConfig.obstacle_block_clearance values (m) to pair with each clearance "
        "[0: the spawn of runs stored before the option]",
    )
    p.add_argument("--episodes", type=int, default=1024)
    p.add_argument("--steps", type=int, default=3)
    p.add_argument("--seed", type=int, default=7)
    args = p.parse_args(argv)
    if args.episodes < 1 or args.steps < 1:
        p.error("--episodes and --steps must be positive")

    from ddpg_jax.evaluation import record_episodes
    from mjx_fetch import EnvConfig, FetchPickAndPlace

    def frame(state):
        m = state.metrics
        return m["collided"], m["obstacle_distance"], state.obs["achieved_goal"]

    rows = []
    for clearance, block_clearance in itertools.product(args.clearances, args.block_clearances):
        try:
            config = EnvConfig(
                scenario="s2",
                obstacle_clearance=clearance,
                obstacle_block_clearance=block_clearance,
                episode_length=args.steps,
            )
            env = FetchPickAndPlace(config)
        except ValueError as e:
            p.error(str(e))
        collided, r_o, block = record_episodes(
            env, zero_controller(env), args.episodes, args.seed, frame
        )
        row = {
            "obstacle_clearance": clearance,
            "obstacle_block_clearance": block_clearance,
            **summarise(collided, r_o[0], block),
        }
        rows.append(row)
        print(json.dumps(row), flush=True)

    print(
        "\n| obstacle_clearance | obstacle_block_clearance | "
        + " | ".join(f"collided after step {t + 1}" for t in range(args.steps))
        + f" | block moved > 1 cm by step {args.steps} |"
    )
    print("|---|---|" + "---|" * (args.steps + 1))
    for row in rows:
        cells = " | ".join(f"{100 * c:.2f}%" for c in row["collided_after_step"])
        clearances = f"{row['obstacle_clearance']:g} m | {row['obstacle_block_clearance']:g} m"
        print(f"| {clearances} | {cells} | {100 * row['block_moved_over_1cm']:.2f}% |")


if __name__ == "__main__":
    main()
