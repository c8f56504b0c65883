"""Several training configurations, one after another, under one time budget each.

    python benchmarks/sweep.py --out-dir runs/sweep-s1 --time-limit 240 \\
        --common "--scenario s1 --reward sparse --num-envs 4096" \\
        --case base "--n-batches 1000" --case more-updates "--n-batches 2500"

Each case runs ``train.py <common> <case flags> --time-limit T --run-dir
OUT/<name>`` in its own process (cold compile: ``--jax-cache-dir none``
unless --warm-cache), its output in OUT/<name>.log. Then one table: time to
each test-success level (compile included), best and final success, training
env-steps/s, from each run's metrics.csv (benchmarks/time_to_success.py).
The table also goes to OUT/sweep.md, and to OUT/sweep.json with each case's
per-epoch curve (success, losses, Q against env steps, updates and wall
time). A case that fails gets its exit code in the table and the sweep goes
on; Ctrl-C stops the case in flight (train.py checkpoints it) and reports
what ran.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from benchmarks.time_to_success import summarize  # noqa: E402
from ddpg_jax.run_logging import read_metrics_csv  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
NAME = re.compile(r"^[A-Za-z0-9._-]+$")


def case_command(common: str, flags: str, run_dir: Path, time_limit: float | None, warm: bool):
    cmd = [sys.executable, str(ROOT / "train.py"), *shlex.split(common), *shlex.split(flags)]
    if time_limit is not None:
        cmd += ["--time-limit", str(time_limit)]
    if not warm:
        cmd += ["--jax-cache-dir", "none"]
    return cmd + ["--run-dir", str(run_dir)]


def run_case(cmd: list[str], log_path: Path) -> int:
    with open(log_path, "w") as log:
        log.write(shlex.join(cmd) + "\n")
        log.flush()
        process = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, cwd=ROOT)
        try:
            return process.wait()
        except KeyboardInterrupt:
            process.wait()  # train.py ends the epoch, checkpoints and exits
            raise


# Per-epoch columns of metrics.csv that sweep.json keeps for each case.
CURVE = (
    "epoch", "env_steps", "updates", "wall_time", "test/is_success", "rollout/is_success",
    "rollout/collided", "loss/critic", "loss/actor", "q/policy",
)  # fmt: skip


def case_row(name: str, flags: str, run_dir: Path, code: int, levels: list[float]) -> dict:
    row = {"case": name, "flags": flags, "exit": code}
    metrics = run_dir / "metrics.csv"
    rows = read_metrics_csv(str(metrics)) if metrics.is_file() else []
    if rows:
        row.update(summarize(rows, levels))
        row["wall_time"] = float(rows[-1]["wall_time"])
        row["env_steps"] = int(rows[-1]["env_steps"])
        row["curve"] = [{k: _number(r.get(k, "")) for k in CURVE} for r in rows]
    return row


def _number(text: str):
    try:
        return float(text)
    except ValueError:
        return None


def format_table(rows: list[dict], levels: list[float]) -> str:
    heads = [f">= {100 * lv:.0f}% at s" for lv in levels]
    lines = [
        "| case | flags | epochs | env steps | wall s | best % | final % | "
        + " | ".join(heads)
        + " | train env-steps/s |",
        "|---|---|---|---|---|---|---|" + "---|" * len(levels) + "---|",
    ]
    for r in rows:
        if "epochs" not in r:
            cells = ["-"] * (5 + len(levels))
            lines.append(
                f"| {r['case']} | `{r['flags']}` | failed (exit {r['exit']}) | "
                + " | ".join(cells)
                + " |"
            )
            continue
        hits = []
        for lv in levels:
            hit = r["reached"].get(lv)
            hits.append("-" if hit is None else f"{hit['wall_time']:.0f}")
        note = "" if r["exit"] == 0 else f" (exit {r['exit']})"
        lines.append(
            f"| {r['case']}{note} | `{r['flags']}` | {r['epochs']} | {r['env_steps']:,} | "
            f"{r['wall_time']:.0f} | {100 * r['best_test_success']:.1f} | "
            f"{100 * r['final_test_success']:.1f} | " + " | ".join(hits) + " | "
            f"{r['train_env_steps_per_s']:,.0f} |"
        )
    return "\n".join(lines)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--out-dir", required=True, type=Path)
    p.add_argument(
        "--case",
        nargs=2,
        action="append",
        required=True,
        metavar=("NAME", "FLAGS"),
        help="a case: its name and its train.py flags, as one quoted string (repeatable)",
    )
    p.add_argument("--common", default="", help="train.py flags for every case")
    p.add_argument("--time-limit", type=float, help="train.py --time-limit for every case")
    p.add_argument("--levels", type=float, nargs="+", default=[0.5, 0.9, 0.95])
    p.add_argument("--warm-cache", action="store_true", help="use JAX's persistent cache")
    args = p.parse_args(argv)
    names = [name for name, _ in args.case]
    for name in names:
        if not NAME.match(name):
            p.error(f"--case name {name!r}: use letters, digits, '.', '_' and '-'")
    if len(set(names)) != len(names):
        p.error("--case names must differ")
    if args.time_limit is not None and args.time_limit <= 0:
        p.error("--time-limit must be positive")
    taken = [
        n for n in names if (args.out_dir / n).exists() or (args.out_dir / f"{n}.log").exists()
    ]
    if taken:
        p.error(f"{args.out_dir} already holds {', '.join(taken)}: choose another --out-dir")
    args.out_dir.mkdir(parents=True, exist_ok=True)

    rows = []
    try:
        for i, (name, flags) in enumerate(args.case, 1):
            run_dir = args.out_dir / name
            cmd = case_command(args.common, flags, run_dir, args.time_limit, args.warm_cache)
            print(f"[{i}/{len(args.case)}] {name}: {shlex.join(cmd[1:])}", flush=True)
            code = run_case(cmd, args.out_dir / f"{name}.log")
            rows.append(case_row(name, flags, run_dir, code, args.levels))
            print(f"  exit {code}; log {args.out_dir / name}.log", flush=True)
    except KeyboardInterrupt:
        print("interrupted: reporting the cases that ran", flush=True)
        if len(rows) < len(names):
            name, flags = args.case[len(rows)]
            rows.append(case_row(name, flags, args.out_dir / name, -2, args.levels))

    table = format_table(rows, args.levels)
    header = f"common: `{args.common}`; time limit per case: {args.time_limit} s\n\n"
    (args.out_dir / "sweep.md").write_text(header + table + "\n")
    serial = [{**r, "reached": {str(k): v for k, v in r.get("reached", {}).items()}} for r in rows]
    (args.out_dir / "sweep.json").write_text(json.dumps(serial, indent=1))
    print("\n" + header + table)
    return 0 if all(r["exit"] == 0 for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
