"""Evaluate trained runs: the paper's Table I from many fresh episodes, or plot curves.

    python eval.py --run runs/s2-sparse-20261214-120000 --episodes 100000
    python eval.py --run RUN_A --run RUN_B --compare-paper
    python eval.py --plot curves.png --run RUN_A --run RUN_B --x env_steps

Evaluation loads each run's last checkpoint (read-only), rebuilds the env from
its config.json and runs the deterministic policy on --episodes fresh
episodes, --chunk at a time (one compiled vmapped unroll per chunk; the chunk
bounds device memory and does not change the numbers). It prints one Table I
row per run (success, failed to reach, collision with 95% Wilson intervals,
mean final distance, episodes/s) and writes eval.json and eval.md into each
run directory. The logic is in ddpg_jax.evaluation and ddpg_jax.plots.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import sys

# ddpg_jax imports brax, which imports mujoco.mjx: silence its "Failed to import warp" prints.
with contextlib.redirect_stdout(io.StringIO()):
    from ddpg_jax import evaluation, plots
    from ddpg_jax import run as run_lib


class UsageError(Exception):
    pass


class Parser(argparse.ArgumentParser):
    """Bad arguments raise UsageError (printed as one line) instead of usage + exit."""

    def error(self, message):
        raise UsageError(message)


def parse_int(text: str) -> int:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not value.is_integer():
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}")
    return int(value)


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(
        prog="eval.py",
        description=__doc__.split("\n\n")[0],
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog=__doc__.split("\n\n", 1)[1],
    )
    parser.add_argument("--run", action="append", required=True, metavar="RUN_DIR",
                        help="a run directory (repeat for several runs: one table)")  # fmt: skip
    parser.add_argument("--episodes", type=parse_int, default=evaluation.DEFAULT_EPISODES,
                        help="fresh episodes per run (default: %(default)s, as Table I)")  # fmt: skip
    parser.add_argument("--seed", type=parse_int, default=0,
                        help="seed of the evaluation episodes (default: %(default)s)")  # fmt: skip
    parser.add_argument("--chunk", type=parse_int, default=evaluation.DEFAULT_CHUNK,
                        help="episodes per compiled unroll; bounds device memory "
                        "(default: %(default)s)")  # fmt: skip
    parser.add_argument("--compare-paper", action="store_true",
                        help="print the paper's Table I row beside each run's")  # fmt: skip
    parser.add_argument("--plot", metavar="OUT_PNG",
                        help="plot the runs' metrics.csv curves to this PNG instead of evaluating")  # fmt: skip
    parser.add_argument("--x", choices=tuple(plots.X_AXES), default="epoch",
                        help="x axis of --plot (default: %(default)s)")  # fmt: skip
    parser.add_argument("--layout", choices=plots.LAYOUTS, default="auto",
                        help="--plot: runs overlaid in one row, or one row each "
                        "(auto: rows for two runs)")  # fmt: skip
    return parser


def _progress():
    from tqdm import tqdm

    def bar(iterable, **kwargs):
        return tqdm(iterable, file=sys.stderr, leave=False, disable=None, **kwargs)

    return bar


def main(argv: list[str] | None = None) -> int:
    try:
        args = build_parser().parse_args(argv)
        if args.plot:
            out = plots.plot_runs(args.run, args.plot, x=args.x, layout=args.layout)
            print(f"wrote {out}")
            return 0
        evaluation.check_counts(args.episodes, args.chunk)
        if not 0 <= args.seed < 2**32:
            raise run_lib.RunError(f"--seed must be an int in [0, 2^32), got {args.seed}")
        records = []
        for run_dir in args.run:
            record = evaluation.evaluate_run(
                run_dir, args.episodes, seed=args.seed, chunk=args.chunk, progress=_progress()
            )
            print(
                f"{run_dir}: epoch {record['checkpoint_epoch']}, {record['episodes']} episodes "
                f"in {record['eval_seconds']:.1f} s (+{record['compile_seconds']:.1f} s compile); "
                f"wrote eval.json, eval.md"
            )
            records.append(record)
    except (UsageError, run_lib.RunError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("error: interrupted", file=sys.stderr)
        return 130
    print()
    print(evaluation.markdown_table(records, compare_paper=args.compare_paper))
    return 0


if __name__ == "__main__":
    sys.exit(main())
