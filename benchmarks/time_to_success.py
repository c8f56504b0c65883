"""Time to a test-success level, from a run's metrics.csv.

    python benchmarks/time_to_success.py runs/s1-sparse-... [--levels 0.5 0.9 0.95]
    python benchmarks/time_to_success.py runs/s2-... --levels 0.9 --max-collided 0.03

For each level: the first epoch whose deterministic test success reaches it
(and, with --max-collided, whose test collision rate is at most that: S2's
target is both), its env steps and the wall-clock seconds since the run
started (compile included). Epochs trained with the obstacle a ghost
(--obstacle-ghost, before a curriculum stage made it solid) do not count:
their test is not S2's. Also the median training env-steps/s over the epochs after the
first (the first includes compile).
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
from pathlib import Path

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from ddpg_jax.run_logging import read_metrics_csv  # noqa: E402


def summarize(
    rows: list[dict[str, str]],
    levels: list[float],
    max_collided: float | None = None,
    not_counted: frozenset[int] = frozenset(),
) -> dict:
    """``not_counted``: epochs that never count as reaching a level (a ghost phase)."""
    if not rows:
        raise ValueError("metrics.csv has no rows")
    success = [float(r["test/is_success"]) for r in rows]
    counted = [int(r["epoch"]) not in not_counted for r in rows]
    allowed = counted
    if max_collided is not None:
        if any(not r.get("test/collided") for r in rows):
            raise ValueError("--max-collided needs test/collided in every metrics.csv row")
        allowed = [
            ok and float(r["test/collided"]) <= max_collided
            for ok, r in zip(allowed, rows, strict=True)
        ]
    reached = {}
    for level in levels:
        hit = next(
            (
                i
                for i, (s, ok) in enumerate(zip(success, allowed, strict=True))
                if s >= level and ok
            ),
            None,
        )
        reached[level] = (
            None
            if hit is None
            else {
                "epoch": int(rows[hit]["epoch"]),
                "env_steps": int(rows[hit]["env_steps"]),
                "wall_time": float(rows[hit]["wall_time"]),
            }
        )
    rates = [float(r["env_steps_per_s"]) for r in rows[1:]] or [float(rows[0]["env_steps_per_s"])]
    counted_success = [s for s, ok in zip(success, counted, strict=True) if ok]
    return {
        "epochs": len(rows),
        "final_test_success": counted_success[-1] if counted_success else None,
        "best_test_success": max(counted_success) if counted_success else None,
        "train_env_steps_per_s": statistics.median(rates),
        "reached": reached,
    }


def ghost_epochs(run_dir: str, epochs: list[int]) -> frozenset[int]:
    """Of ``epochs``, those the run trained (and tested) with --obstacle-ghost on,
    from its config.json's spec and recorded changes (none without a config.json)."""
    if not os.path.isfile(os.path.join(run_dir, "config.json")):
        return frozenset()
    from ddpg_jax import trained

    stored, spec = trained.read_run_spec(Path(run_dir))
    at = lambda epoch: trained.spec_trained_at(stored, spec, epoch).env_config
    return frozenset(e for e in epochs if at(e).get("obstacle_ghost"))


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("run_dir")
    p.add_argument("--levels", type=float, nargs="+", default=[0.5, 0.9, 0.95])
    p.add_argument(
        "--max-collided",
        type=float,
        default=None,
        help="count an epoch only when its test collision rate is at most this (S2: 0.03)",
    )
    args = p.parse_args(argv)
    path = os.path.join(args.run_dir, "metrics.csv")
    if not os.path.isfile(path):
        p.error(f"no metrics.csv in {args.run_dir}")
    rows = read_metrics_csv(path)
    ghost = ghost_epochs(args.run_dir, [int(r["epoch"]) for r in rows])
    if ghost:
        print(
            f"epochs {min(ghost)}-{max(ghost)} (of {len(rows)}) trained and tested with the "
            "obstacle a ghost (not S2): not counted"
        )
    try:
        s = summarize(rows, args.levels, args.max_collided, not_counted=ghost)
    except ValueError as e:
        p.error(str(e))
    pct = lambda v: "-" if v is None else f"{100 * v:.1f}%"
    counted = " (counted epochs)" if ghost else ""
    print(
        f"{s['epochs']} epochs, final test success{counted} {pct(s['final_test_success'])}, "
        f"best {pct(s['best_test_success'])}, "
        f"training {s['train_env_steps_per_s']:,.0f} env-steps/s"
    )
    cap = "" if args.max_collided is None else f", collisions <= {100 * args.max_collided:g}%"
    print(f"| test success{cap} | epoch | env steps | wall-clock s (incl. compile) |")
    print("|---|---|---|---|")
    for level, hit in s["reached"].items():
        if hit is None:
            print(f"| >= {100 * level:.0f}% | not reached | - | - |")
        else:
            print(
                f"| >= {100 * level:.0f}% | {hit['epoch']} | {hit['env_steps']:,} | "
                f"{hit['wall_time']:.0f} |"
            )


if __name__ == "__main__":
    main()
