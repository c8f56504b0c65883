"""Where, when and how a policy hits the S2 obstacle.

    python benchmarks/collision_anatomy.py --run benchmarks/trained/s2-sparse-2048envs --episodes 256
    python benchmarks/collision_anatomy.py --expert --episodes 256     # the scripted expert
    python benchmarks/collision_anatomy.py --expert --obstacle-clearance 0   # on the old spawn

Rolls the run's deterministic policy (on the run's own env) or the scripted
expert (on today's default S2 env) over fresh episodes; `--obstacle-clearance`
replaces either env's spawn clearance (EnvConfig.obstacle_clearance, m). At every control
step it records which robot geoms touch the obstacle at the step's last
substep, R_o (grip site to the obstacle's surface, the sparse penalty's
distance) and the grip-site-to-block distance. Per collided episode it
reports:

- the geom touching at the end of the step that latched the collision;
- the step of the first collision;
- whether the block was between the fingers then, the grip-site-to-block
  distance then, and whether the gripper had come within 3 cm of the block
  before (``grip_block_at_collision_quartiles``, ``reached_block_before``);
- the smallest R_o up to that step.

It also reports the spawn: R_o at reset. A contact that starts and ends
between two control steps is counted as "(within a step)": the collision
flag sees every substep, this recording only the last.
"""

from __future__ import annotations

import argparse
import collections
import json
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
import mjx_fetch  # noqa: E402, F401  (XLA's CPU flags, before JAX starts)
from benchmarks.policy_motion import NEAR_BLOCK  # noqa: E402  ("reached the block")

HELD_DISTANCE = 0.03  # grip site to block centre (m): the block is between the fingers
SPAWN_NEAR = 0.05  # R_o at reset (m) below which a collision may be unavoidable


def anatomy(hits, collided, r_o, grip_block, names) -> dict:
    """Summarise recorded episodes (numpy, no JAX).

    Args:
      hits: (T + 1, E, G) bool, geom g touches the obstacle at step t.
      collided: (T + 1, E) the latched collision flag (0/1).
      r_o: (T + 1, E) R_o in m; grip_block: (T + 1, E) grip site to block, m.
      names: G geom names.
    """
    hits, collided = np.asarray(hits, bool), np.asarray(collided) > 0
    episodes = collided.shape[1]
    hit_eps = np.flatnonzero(collided[-1])
    first_geom, touched = collections.Counter(), collections.Counter()
    steps, held, r_min, apart, reached = [], [], [], [], []
    for e in hit_eps:
        t = int(np.argmax(collided[:, e]))
        steps.append(t)
        held.append(bool(grip_block[t, e] < HELD_DISTANCE))
        apart.append(float(grip_block[t, e]))
        reached.append(bool(np.min(grip_block[: max(t, 1), e]) < NEAR_BLOCK))
        r_min.append(float(np.min(r_o[: max(t, 1), e])))
        at_t = np.flatnonzero(hits[t, e])  # the step whose substeps latched the flag
        first_geom[names[int(at_t[0])] if len(at_t) else "(within a step)"] += 1
        for g in np.flatnonzero(hits[:, e].any(axis=0)):
            touched[names[g]] += 1
    spawn = np.asarray(r_o[0])
    near = spawn < SPAWN_NEAR
    quartiles = np.percentile(steps, [25, 50, 75]).tolist() if steps else None
    return {
        "episodes": episodes,
        "collided": len(hit_eps),
        "first_geom": dict(first_geom.most_common()),
        "episodes_touching": dict(touched.most_common()),
        "collision_step_quartiles": quartiles,
        "held_at_collision": float(np.mean(held)) if held else None,
        "grip_block_at_collision_quartiles": (
            np.percentile(apart, [25, 50, 75]).tolist() if apart else None
        ),
        "reached_block_before": float(np.mean(reached)) if reached else None,
        "median_min_r_o_before": float(np.median(r_min)) if r_min else None,
        "spawn_r_o_below": {f"{d:.2f}": float(np.mean(spawn < d)) for d in (0.02, 0.05, 0.1)},
        # The spawn floor: how many collisions started near the obstacle, and
        # the collision rate of the episodes that did not.
        "collided_spawned_near": int(np.sum(collided[-1] & near)),
        "collision_rate_spawned_far": (
            float(np.mean(collided[-1][~near])) if np.any(~near) else None
        ),
    }


def record(env, act, episodes: int, seed: int):
    """(hits, collided, r_o, grip_block) of ``episodes`` fresh episodes, as numpy."""
    import jax
    import jax.numpy as jnp

    from ddpg_jax.evaluation import record_episodes

    robot = np.flatnonzero(np.asarray(env._robot_geoms))

    def frame(state):
        o = state.obs["observation"]
        return (
            jax.vmap(env.obstacle_touches)(state.data)[:, robot],
            state.metrics["collided"],
            state.metrics["obstacle_distance"],
            jnp.linalg.norm(o[:, 0:3] - o[:, 3:6], axis=-1),
        )

    return record_episodes(env, act, episodes, seed, frame)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    who = p.add_mutually_exclusive_group(required=True)
    who.add_argument("--run", help="an S2 run directory with a checkpoint")
    who.add_argument("--expert", action="store_true", help="the scripted expert instead")
    p.add_argument("--episodes", type=int, default=256)
    p.add_argument("--seed", type=int, default=7)
    p.add_argument(
        "--obstacle-clearance",
        type=float,
        help="the obstacle's spawn clearance in m (default: the run's own, or EnvConfig's)",
    )
    args = p.parse_args(argv)
    if args.episodes < 1:
        p.error("--episodes must be positive")

    import mujoco

    from benchmarks.expert_rates import expert_controller
    from ddpg_jax import trained
    from ddpg_jax.evaluation import checkpoint_controller
    from ddpg_jax.spec import RunError
    from mjx_fetch import EnvConfig, FetchPickAndPlace

    clearance = (
        {} if args.obstacle_clearance is None else {"obstacle_clearance": args.obstacle_clearance}
    )
    try:
        if args.expert:
            env = FetchPickAndPlace(EnvConfig(scenario="s2", **clearance))
        else:
            policy = trained.load_policy(args.run).with_env_config(**clearance)
            env = policy.env
    except (RunError, ValueError) as e:
        p.error(str(e))
    if args.expert:
        act = expert_controller(env)
    else:
        if not env.config.has_obstacle:
            p.error(f"{args.run} is an S1 run: there is no obstacle to hit")
        act = checkpoint_controller(policy)

    names = [
        mujoco.mj_id2name(env.mj_model, mujoco.mjtObj.mjOBJ_GEOM, int(g))
        for g in np.flatnonzero(np.asarray(env._robot_geoms))
    ]
    result = anatomy(*record(env, act, args.episodes, args.seed), names)
    print(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
