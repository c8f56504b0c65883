"""Evaluate trained runs: the paper's Table I from many fresh episodes, or plot curves.

    python eval.py --run runs/s2-sparse-20261214-120000 --episodes 100000
    python eval.py --run RUN_A --run RUN_B --compare-paper
    python eval.py --reuse --run S2_SEED0 --run S2_SEED1 --run S2_SEED2   # mean over seeds
    python eval.py --plot curves.png --run RUN_A --run RUN_B --x env_steps
    python eval.py --run RUN_DIR --video out.mp4 --video-episodes 4
    python eval.py --run S1_RUN_DIR --backend gymnasium --episodes 300

Evaluation loads each run's last checkpoint (or --epoch's; read-only), rebuilds
the env from its config.json and runs the deterministic policy on --episodes
fresh episodes, at most --chunk at a time (one compiled vmapped unroll per
chunk, the chunks of equal size; the chunk bounds device memory and changes no
episode's key, though XLA may round a batch of another size in the last bit).
It says what it is about to run before each compile, and prints one Table I
row per run (success, failed to reach, collision with 95% Wilson intervals,
mean final distance, episodes/s) and writes eval.json and eval.md into each
run directory. Runs that differ only in their training seed get one more
row: mean, standard deviation, min and max over the seeds; --reuse takes
each run's eval.json (same checkpoint, episodes and seed) instead of
evaluating again. The logic is in ddpg_jax.evaluation and ddpg_jax.plots.

--video renders --video-episodes episodes of the deterministic policy (one
jitted MJX unroll, then MuJoCo's renderer on the host, camera "workspace")
to an .mp4 (imageio-ffmpeg) or .gif, with a frame counter and each episode's
outcome; it needs a headless OpenGL (EGL or OSMesa, found by itself unless
MUJOCO_GL is set). --backend gymnasium runs an S1 run's policy on
Gymnasium-Robotics FetchPickAndPlace-v4 (CPU MuJoCo) and prints its success
beside the MJX env's on as many episodes (from eval.json when it holds the
same checkpoint, episodes and seed, else evaluated and written to eval.json only
where the run has none; --no-mjx skips it); it writes eval_gymnasium.json
(ddpg_jax.video, ddpg_jax.reference_eval).
"""

from __future__ import annotations

import argparse
import signal
import sys
import time
from pathlib import Path

from ddpg_jax import evaluation, plots, reference_eval, resources, trained, video
from ddpg_jax import run as run_lib
from ddpg_jax.cli import Parser, UsageError, parse_int


def parse_size(text: str) -> tuple[int, int]:
    try:
        width, height = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"not WIDTHxHEIGHT: {text!r}") from None
    return width, height


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(
        prog="eval.py",
        description=__doc__.split("\n\n")[0],
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog=__doc__.split("\n\n", 1)[1],
    )
    parser.add_argument("--run", action="append", required=True, metavar="RUN_DIR",
                        help="a run directory (repeat for several runs: one table)")  # fmt: skip
    parser.add_argument("--episodes", type=parse_int, default=None,
                        help=f"fresh episodes per run (default: {evaluation.DEFAULT_EPISODES}, as "
                        f"Table I; {reference_eval.DEFAULT_EPISODES} with --backend gymnasium)")  # fmt: skip
    parser.add_argument("--backend", choices=("mjx", "gymnasium"), default="mjx",
                        help="mjx: the run's MJX env (default); gymnasium: an S1 policy on "
                        "Gymnasium-Robotics FetchPickAndPlace-v4, beside the MJX numbers")  # fmt: skip
    parser.add_argument("--no-mjx", action="store_true",
                        help="--backend gymnasium: report the reference only")  # fmt: skip
    parser.add_argument("--video", metavar="OUT",
                        help="render episodes of the policy to this .mp4 or .gif instead of evaluating")  # fmt: skip
    parser.add_argument("--video-episodes", type=parse_int, default=None,
                        help=f"--video: episodes to render (default: {MODE_DEFAULTS['video_episodes']})")  # fmt: skip
    parser.add_argument("--video-size", type=parse_size, default=None, metavar="WxH",
                        help="--video: frame size in pixels (default: {}x{})".format(*MODE_DEFAULTS["video_size"]))  # fmt: skip
    parser.add_argument("--epoch", type=parse_int, default=None,
                        help="evaluate (or render) this kept checkpoint instead of the last, e.g. "
                        "a run's best epoch in metrics.csv (train.py --keep-checkpoints keeps more)")  # fmt: skip
    parser.add_argument("--seed", type=parse_int, default=0,
                        help="seed of the evaluation episodes (default: %(default)s)")  # fmt: skip
    parser.add_argument("--chunk", type=parse_int, default=evaluation.DEFAULT_CHUNK,
                        help="most episodes per compiled unroll, the episodes split into "
                        "equal chunks; bounds device memory (default: %(default)s)")  # fmt: skip
    parser.add_argument("--reuse", action="store_true",
                        help="take a run's eval.json instead of evaluating when it holds the same "
                        "checkpoint, episodes and seed (e.g. to tabulate seeds evaluated apart)")  # fmt: skip
    parser.add_argument("--compare-paper", action="store_true",
                        help="print the paper's Table I row beside each run's")  # fmt: skip
    parser.add_argument("--plot", metavar="OUT_PNG",
                        help="plot the runs' metrics.csv curves to this PNG instead of evaluating")  # fmt: skip
    parser.add_argument("--x", choices=tuple(plots.X_AXES), default=None,
                        help=f"x axis of --plot (default: {MODE_DEFAULTS['x']})")  # fmt: skip
    parser.add_argument("--layout", choices=plots.LAYOUTS, default=None,
                        help="--plot: runs overlaid in one row, or one row each "
                        f"(default {MODE_DEFAULTS['layout']}: rows for two runs)")  # fmt: skip
    parser.add_argument("--allow-slow-cpu", action="store_true",
                        help="without a GPU/TPU, evaluate as many episodes as asked even when "
                        "that takes over 15 minutes (by default refused with its cost)")  # fmt: skip
    return parser


# The flags that only one job reads: given for another they would be ignored, so
# they are refused; their defaults are filled in once that is checked.
MODE_DEFAULTS = {"video_episodes": 4, "video_size": (640, 480), "x": "epoch", "layout": "auto"}
MODE_FLAGS = {
    "--video": ("video_episodes", "video_size"),
    "--plot": ("x", "layout"),
    "--backend gymnasium": ("no_mjx",),
}


def check_mode_flags(args) -> None:
    """UsageError for a flag of a job not asked for; then the defaults, in place."""
    if args.plot and args.video:
        raise UsageError("--plot and --video are two jobs: run eval.py once for each")
    active = {
        "--video": bool(args.video),
        "--plot": bool(args.plot),
        "--backend gymnasium": args.backend == "gymnasium",
    }
    for job, names in MODE_FLAGS.items():
        for name in names:
            if getattr(args, name) not in (None, False) and not active[job]:
                raise UsageError(f"--{name.replace('_', '-')} applies to {job} only")
    for name, default in MODE_DEFAULTS.items():
        if getattr(args, name) is None:
            setattr(args, name, default)


def check_cpu_cost(args, episodes: int) -> None:
    """Without an accelerator, a RunError with the cost when the Fetch runs to be
    evaluated (those --reuse does not serve) would take over 15 minutes."""
    import jax

    if args.allow_slow_cpu or jax.default_backend() != "cpu":
        return
    steps = runs = 0
    cost_steps = 0.0
    for run_dir in args.run:
        _, spec = trained.read_run_spec(Path(run_dir))
        if spec.env != "fetch" or (
            args.reuse
            and evaluation.stored_run_record(run_dir, episodes, seed=args.seed, epoch=args.epoch)
        ):
            continue
        steps, runs = steps + episodes * spec.episode_length, runs + 1
        cost_steps += resources.eval_cost_steps(spec, episodes)
    if runs and resources.estimate_cpu_eval_seconds(runs, cost_steps) > run_lib.SLOW_CPU_SECONDS:
        text = resources.cpu_eval_text(episodes, steps, runs, fewer=1000, cost_steps=cost_steps)
        raise run_lib.RunError(text)


def start_line(policy: trained.PolicyCheckpoint, episodes: int, chunk: int) -> str:
    """What an evaluation is about to do, said once its checkpoint loaded and before
    the compile: the chunks and, without an accelerator, the time it will take (a
    10^4-episode CPU run is silent for minutes otherwise)."""
    import jax

    size = evaluation.chunk_size(episodes, chunk)
    chunks = -(-episodes // size)
    line = (
        f"{policy.run_dir}: epoch {policy.epoch}, {resources.count(episodes, 'episode')} in "
        f"{resources.count(chunks, 'chunk')} of {size:,}; compiling the unroll"
    )
    if jax.default_backend() == "cpu" and policy.spec.env == "fetch":
        seconds = resources.run_cpu_eval_seconds(policy.spec, episodes)
        line += f" (~{resources.duration(seconds)} on this CPU, compile included)"
    return line


LINE_SECONDS = 30.0  # progress lines in a log: at most one this often


def _progress():
    """A tqdm bar on a terminal; elsewhere (a log file) plain lines, _progress_lines."""
    if not sys.stderr.isatty():
        return _progress_lines
    from tqdm import tqdm

    def bar(iterable, **kwargs):
        return tqdm(iterable, file=sys.stderr, leave=False, **kwargs)

    return bar


def _progress_lines(iterable, total: int | None = None, desc: str = "", unit: str = "it", **_):
    """Progress as plain lines: after the last item, and at most one per LINE_SECONDS."""
    total = len(iterable) if total is None else total
    start = last = time.perf_counter()
    for done, item in enumerate(iterable, 1):
        yield item
        now = time.perf_counter()
        if done == total or now - last >= LINE_SECONDS:
            last, elapsed = now, now - start
            left = elapsed / done * (total - done)
            print(
                f"{desc}: {unit} {done}/{total} done, {elapsed:.0f} s (~{left:.0f} s left)",
                file=sys.stderr,
                flush=True,
            )


def _one_run(args, what: str) -> str:
    if len(args.run) != 1:
        raise run_lib.RunError(f"{what} takes one --run, got {len(args.run)}")
    return args.run[0]


def _video(args) -> int:
    run_dir = _one_run(args, "--video")
    if args.backend != "mjx":
        raise run_lib.RunError("--video renders the MJX env: drop --backend gymnasium")
    if args.video_episodes < 1:
        raise run_lib.RunError(
            f"--video-episodes must be a positive int, got {args.video_episodes}"
        )
    video.video_path(args.video)  # a bad name fails before anything loads
    width, height = args.video_size
    if width < 1 or height < 1:
        raise run_lib.RunError(f"--video-size must be positive, got {width}x{height}")
    if str(args.video).lower().endswith(".mp4") and (width % 2 or height % 2):
        raise run_lib.RunError(
            f"--video-size: an .mp4 needs an even width and height (H.264), got "
            f"{width}x{height}; write a .gif for odd sizes"
        )
    video.select_gl_backend()
    policy = trained.load_policy(run_dir, args.epoch)
    result = video.render_video(
        policy, args.video, episodes=args.video_episodes, seed=args.seed, height=height, width=width
    )
    if result["notice"]:
        print(f"note: {result['notice']}", file=sys.stderr)
    outcomes = ", ".join(result["outcomes"])
    print(
        f"wrote {result['path']}: {resources.count(result['episodes'], 'episode')} x "
        f"{result['frames_per_episode']} "
        f"frames at {result['fps']:g} fps ({width}x{height}, MUJOCO_GL={result['gl_backend']}); "
        f"outcomes: {outcomes}"
    )
    return 0


def _gymnasium(args) -> int:
    run_dir = _one_run(args, "--backend gymnasium")
    episodes = reference_eval.DEFAULT_EPISODES if args.episodes is None else args.episodes
    evaluation.check_counts(episodes, args.chunk)
    record = reference_eval.evaluate_run_reference(
        run_dir, episodes, seed=args.seed, chunk=args.chunk, mjx=not args.no_mjx,
        progress=_progress(), epoch=args.epoch,
    )  # fmt: skip
    print(f"{run_dir}: epoch {record['checkpoint_epoch']}, wrote eval_gymnasium.json")
    print()
    print(reference_eval.markdown_table(record))
    return 0


def main(argv: list[str] | None = None) -> int:
    try:
        args = build_parser().parse_args(argv)
        check_mode_flags(args)
        if args.plot:
            out = plots.plot_runs(args.run, args.plot, x=args.x, layout=args.layout)
            print(f"wrote {out}")
            return 0
        if not 0 <= args.seed < 2**32:
            raise run_lib.RunError(f"--seed must be an int in [0, 2^32), got {args.seed}")
        if args.video:
            return _video(args)
        if args.backend == "gymnasium":
            return _gymnasium(args)
        episodes = evaluation.DEFAULT_EPISODES if args.episodes is None else args.episodes
        evaluation.check_counts(episodes, args.chunk)
        check_cpu_cost(args, episodes)
        records = []
        for run_dir in args.run:
            record = evaluation.evaluate_run(
                run_dir, episodes, seed=args.seed, chunk=args.chunk, progress=_progress(),
                reuse=args.reuse, epoch=args.epoch,
                announce=lambda policy: print(start_line(policy, episodes, args.chunk),
                                              file=sys.stderr, flush=True),
            )  # fmt: skip
            if record.get("reused"):
                print(f"{run_dir}: epoch {record['checkpoint_epoch']}, from its eval.json")
            else:
                print(
                    f"{run_dir}: epoch {record['checkpoint_epoch']}, {record['episodes']} "
                    f"episodes in {record['eval_seconds']:.1f} s "
                    f"(+{record['compile_seconds']:.1f} s compile); wrote eval.json, eval.md"
                )
            for note in (evaluation.unstable_note(record), evaluation.band_note(record)):
                if note:
                    print(f"{run_dir}: {note}")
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
    # Ctrl-C ends eval.py at once (the OS's default action for SIGINT). Python
    # would raise KeyboardInterrupt only when the chunk the device is computing
    # returns: 320 s after the Ctrl-C for a 2000-episode Fetch chunk on 2 CPU
    # cores. Nothing is left half-written: eval.json and eval.md are replaced whole.
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    sys.exit(main())
