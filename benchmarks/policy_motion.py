"""Where a trained policy's gripper goes, and whether the block goes with it.

    python benchmarks/policy_motion.py --run benchmarks/trained/s1-dense-2048envs \
        --run benchmarks/trained/s1-sparse-2048envs --episodes 64

Rolls each run's deterministic policy on its own env over the same fresh
episodes and reports, averaged over episodes:

- the mean |action| per action dimension (x, y, z, gripper);
- the gripper's path length (the grip site's travel, summed over steps);
- the grip-site-to-block distance at reset, at its closest and at the end,
  and the share of episodes whose gripper came within 3 cm of the block;
- how far the block moved (start to end), the share of blocks that left
  the table (ended 5 cm below their start; with targets, also split by
  targets in the air and on the table), and the share that ended past the
  table's edge without falling (held or pinned by the gripper);
- for targets in the air, the block's horizontal distance to the target at
  the start and at the end;
- when the block got to the target: the share there at the end (overall,
  for targets in the air and on the table) and at any step, the median
  first step there, and the share that left it again.

It tells a policy that does not move (small actions, short path) from one
that moves but never goes to the block (the dense runs of NOTES.md, v6
outcome), which the success rate alone does not.
"""

from __future__ import annotations

import argparse
import json
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
import mjx_fetch  # noqa: E402, F401  (XLA's CPU flags, before JAX starts)

NEAR_BLOCK = 0.03  # m: "the gripper reached the block"
AIR = 0.01  # m: a target this far above the block's start is "in the air"
FELL = 0.05  # m: a block ending this far below its start has left the table


def summarise(
    actions: np.ndarray,
    grip: np.ndarray,
    block: np.ndarray,
    goal: np.ndarray | None = None,
    threshold: float = 0.05,
    table_xy: tuple[float, float, float, float] | None = None,
) -> dict:
    """Per-run averages from actions (T, E, A), grip and block positions (T + 1, E, 3).

    With the targets ``goal`` (E, 3), also when the block got to the target
    (within ``threshold``): at the end, at any step, the median first step
    of those that got there, and the share that got there but left again;
    and, for targets in the air, the block's horizontal distance to the
    target at the start and at the end. With the table top's
    ``table_xy`` = (x_min, x_max, y_min, y_max), the share of blocks that end
    past its edge without falling (held or pinned by the gripper).
    """
    actions, grip, block = (np.asarray(x, np.float64) for x in (actions, grip, block))
    grip_block = np.linalg.norm(grip - block, axis=-1)  # (T + 1, E)
    closest = grip_block.min(axis=0)
    fell = _fell(block)
    past = {}
    if table_xy is not None:
        x_min, x_max, y_min, y_max = table_xy
        x, y = block[-1, :, 0], block[-1, :, 1]
        outside = (x < x_min) | (x > x_max) | (y < y_min) | (y > y_max)
        past = {"block_past_table_edge": float(np.mean(outside & ~fell))}
    return {
        **({} if goal is None else _target_timing(block, goal, threshold)),
        **past,
        "episodes": int(grip.shape[1]),
        "mean_abs_action": np.abs(actions).mean(axis=(0, 1)).round(4).tolist(),
        "gripper_path_m": float(np.linalg.norm(np.diff(grip, axis=0), axis=-1).sum(0).mean()),
        "grip_block_start_m": float(grip_block[0].mean()),
        "grip_block_closest_m": float(closest.mean()),
        "grip_block_end_m": float(grip_block[-1].mean()),
        "reached_block": float(np.mean(closest < NEAR_BLOCK)),
        "block_moved_m": float(np.linalg.norm(block[-1] - block[0], axis=-1).mean()),
        "block_fell": float(np.mean(fell)),
    }


def _mean_over(values: np.ndarray, which: np.ndarray) -> float | None:
    """The mean of (E,) ``values`` over the episodes ``which``; None when there are none."""
    return float(values[which].mean()) if which.any() else None


def _fell(block: np.ndarray) -> np.ndarray:
    """(E,) bool: the block ended FELL below where it started (off the table)."""
    return block[-1, :, 2] < block[0, :, 2] - FELL


def _target_timing(block: np.ndarray, goal: np.ndarray, threshold: float) -> dict:
    goal = np.asarray(goal, np.float64)
    at_target = np.linalg.norm(block - goal, axis=-1) < threshold
    ever = at_target[1:].any(axis=0)  # frame 0 is the reset, before any action
    first = np.argmax(at_target[1:], axis=0) + 1  # the step after which it was there
    in_air = goal[:, 2] - block[0, :, 2] > AIR  # else on the table, where the block starts
    fell = _fell(block)
    xy_start = np.linalg.norm(block[0, :, :2] - goal[:, :2], axis=-1)  # horizontal
    xy_end = np.linalg.norm(block[-1, :, :2] - goal[:, :2], axis=-1)
    return {
        "block_target_end_m": float(np.linalg.norm(block[-1] - goal, axis=-1).mean()),
        "at_target_end": float(at_target[-1].mean()),
        "targets_in_air": float(in_air.mean()),
        "at_target_end_in_air": _mean_over(at_target[-1], in_air),
        "at_target_end_on_table": _mean_over(at_target[-1], ~in_air),
        "at_target_ever": float(ever.mean()),
        "first_step_at_target_median": float(np.median(first[ever])) if ever.any() else None,
        "left_target": float((ever & ~at_target[-1]).mean()),
        "block_fell_in_air": _mean_over(fell, in_air),
        "block_target_xy_start_in_air_m": _mean_over(xy_start, in_air),
        "block_target_xy_end_in_air_m": _mean_over(xy_end, in_air),
        "block_fell_on_table": _mean_over(fell, ~in_air),
    }


def record(env, act, episodes: int, seed: int):
    """(actions (T, E, A), grip (T + 1, E, 3), block (T + 1, E, 3), goal (E, 3)) as numpy."""
    from ddpg_jax.evaluation import record_episodes

    def frame(state):
        # The action taken from this state next; the last frame's is never applied.
        obs = state.obs
        return act(obs), obs["observation"][:, 0:3], obs["achieved_goal"], obs["desired_goal"]

    actions, grip, block, goal = record_episodes(env, act, episodes, seed, frame)
    return actions[:-1], grip, block, goal[0]


def table_top_xy(model) -> tuple[float, float, float, float]:
    """(x_min, x_max, y_min, y_max) of the scene's "table" box geom (m)."""
    import mujoco

    geom = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "table")
    body = model.geom_bodyid[geom]
    centre = model.body_pos[body] + model.geom_pos[geom]
    half = model.geom_size[geom]
    return (
        float(centre[0] - half[0]),
        float(centre[0] + half[0]),
        float(centre[1] - half[1]),
        float(centre[1] + half[1]),
    )


def run_parser(description: str) -> argparse.ArgumentParser:
    """--run (repeatable), --episodes, --seed: the flags of the scripts that roll
    trained policies over fresh episodes (also critic_fit.py)."""
    p = argparse.ArgumentParser(
        description=description, formatter_class=argparse.RawTextHelpFormatter
    )
    p.add_argument("--run", action="append", required=True, help="a run directory (repeatable)")
    p.add_argument("--episodes", type=int, default=64)
    p.add_argument("--seed", type=int, default=3)
    return p


def load_runs(p: argparse.ArgumentParser, args) -> list:
    """The runs' policies (trained.load_policy); bad --episodes or runs end in p.error."""
    if args.episodes < 1:
        p.error("--episodes must be positive")
    from ddpg_jax import trained
    from ddpg_jax.spec import RunError

    try:
        return [trained.load_policy(r) for r in args.run]
    except (RunError, ValueError) as e:
        p.error(str(e))


def main(argv=None):
    p = run_parser(__doc__)
    args = p.parse_args(argv)
    policies = load_runs(p, args)

    from ddpg_jax.evaluation import checkpoint_controller

    results = {}
    for run_dir, policy in zip(args.run, policies, strict=True):
        act = checkpoint_controller(policy)
        threshold = policy.env.config.distance_threshold
        recorded = record(policy.env, act, args.episodes, args.seed)
        table = table_top_xy(policy.env.mj_model)
        results[run_dir] = summarise(*recorded, threshold=threshold, table_xy=table)
        results[run_dir]["epoch"] = policy.epoch
    print(json.dumps(results, indent=1))


if __name__ == "__main__":
    main()
