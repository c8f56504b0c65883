"""Train DDPG + HER on the MJX Fetch pick-and-place task (S1/S2, sparse/dense rewards).

    python train.py --scenario s2 --reward sparse --num-envs 4096 --epochs 100
    python train.py --resume runs/s2-sparse-20261214-120000 --epochs 200
    python train.py --num-envs 16384 --devices 4    # 4096 envs on each of 4 GPUs

Each epoch trains n_cycles cycles (rollouts of all envs, then n_batches
updates), evaluates the deterministic policy, saves a checkpoint and logs a
row. A run directory holds config.json, metrics.csv, tb/ (TensorBoard) and
checkpoints/. Ctrl-C (or SIGTERM) stops after the current epoch with a
checkpoint written; a second one aborts at once. The logic is in
ddpg_jax.run; this file parses arguments and prints.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import types
import typing

from ddpg_jax.cli import Parser, UsageError, parse_int
from ddpg_jax.config import (
    COMPUTE_DTYPES,
    NOISE_TYPES,
    REPLAY_STRATEGIES,
    DDPGConfig,
    default_config,
    paper_config,
)

# Every DDPGConfig field gets a flag; this is its help text (test_train_cli checks coverage).
DDPG_HELP = {
    "hidden_sizes": "hidden layer widths of actor and critic, e.g. 256 256 256 (the paper's 4 layers)",
    "actor_lr": "actor Adam learning rate",
    "critic_lr": "critic Adam learning rate",
    "max_grad_norm": "clip each network's gradient to this global norm ('none': no clipping)",
    "compute_dtype": "matmul dtype of the networks; 'bfloat16': mixed precision, float32 "
    "parameters and losses",
    "batch_size": "transitions per gradient update",
    "n_batches": "gradient updates (critic + actor Adam steps) per cycle",
    "n_cycles": "cycles per epoch; a cycle is rollouts of all envs, then the updates",
    "num_envs": "parallel envs per rollout",
    "rollouts_per_cycle": "rollouts of num_envs envs per cycle",
    "n_test_rollouts": "episodes of the deterministic policy per evaluation (test success)",
    "polyak": "target <- polyak * target + (1 - polyak) * online, in [0, 1)",
    "target_update_every": "updates between polyak steps ('none': one step per cycle, baselines)",
    "gamma": "discount ('none': 1 - 1/T, baselines)",
    "clip_target": "clip critic targets to [reward-min, reward-max] / (1 - gamma)",
    "reward_min": "lowest one-step reward, for the target clip ('none': open); default: the env's",
    "reward_max": "highest one-step reward, for the target clip ('none': open); default: the env's",
    "action_l2": "weight of mean(mu(s)^2) in the actor loss",
    "clip_obs": "clip observations and goals to +-clip_obs before normalising",
    "norm_clip": "clip normalised inputs to +-norm_clip",
    "norm_eps": "floor of the normaliser's std",
    "replay_strategy": "HER relabelling: 'future' (k future goals), 'final', or 'none' (no HER)",
    "replay_k": "HER ratio: relabel with probability 1 - 1/(1 + k)",
    "buffer_size": "replay capacity in transitions (whole episodes), e.g. 1e6",
    "noise_type": "exploration noise: 'gaussian' (noise-eps) or 'ou' (Ornstein-Uhlenbeck)",
    "noise_eps": "std of the Gaussian action noise",
    "random_eps": "probability of a uniform random action",
    "ou_theta": "OU mean reversion",
    "ou_sigma": "OU noise scale",
}
DDPG_CHOICES = {
    "replay_strategy": REPLAY_STRATEGIES,
    "noise_type": NOISE_TYPES,
    "compute_dtype": COMPUTE_DTYPES,
}
DDPG_ALIASES = {
    "n_cycles": ["--cycles-per-epoch"],
    "n_batches": ["--batches-per-cycle"],
    "n_test_rollouts": ["--eval-episodes"],
}
# The EnvConfig fields that matter for training, with their help.
ENV_HELP = {
    "episode_length": (int, "steps per episode T (Fetch: 100; point env: 16)"),
    "action_mode": (str, "'gripper': 4-D actions (Gymnasium); 'fingers': 5-D (the paper)"),
    "dense_obstacle_term": (
        str,
        "dense S2 obstacle term: 'proximity' (penalise nearing it) or 'literal' (eq. 2 as printed)",
    ),
    "c1": (float, "dense reward gain on the block-target distance"),
    "c2": (float, "dense reward gain on the obstacle term"),
    "c3": (float, "gain of the joint-speed penalty c3 * |qdot|^2 (eq. 3; 0: off)"),
    "c_reach": (
        float,
        "not in the paper: reward -c_reach * |grip site - block| (m) each step, a reason "
        "to go to the block that eq. 2 lacks (0: off)",
    ),
    "obstacle_clearance": (
        float,
        "S2: at reset the obstacle's surface at least this far from the grip site (m; 0: anywhere)",
    ),
    "obstacle_block_clearance": (
        float,
        "S2: at reset the obstacle's surface at least this far from the block (m; 0: anywhere)",
    ),
    "collision_penalty": (
        float,
        "S2, not in the paper: reward -C for each step the obstacle touches the robot (0: off) "
        "[default preset: 1, paper: 0]",
    ),
    "obstacle_ghost": (
        bool,
        "S2, not in the paper: the obstacle moves and is observed but touches nothing and "
        "costs nothing (S1's task on S2's observation; a --curriculum stage "
        "obstacle-ghost=false makes it solid)",
    ),
    "distance_threshold": (float, "success radius around the target (m)"),
    "action_cost": (float, "--env point only: reward -action_cost * |a|^2 per step [0]"),
    "obstacle_threshold": (float, "sparse S2 penalty when the obstacle is nearer than this (m)"),
    "timestep": (
        float | None,
        "physics timestep (s; 'none': the XML's 0.005) [none; 0.008 steps 1.6x faster but "
        "training learns the lift later on it]",
    ),
    "solver_iterations": (int | None, "MJX solver iterations ('none': the XML's)"),
    "solver_ls_iterations": (int | None, "MJX line-search iterations ('none': the XML's)"),
    "max_contact_points": (
        int | None,
        "contacts kept per condim group, the deepest ('none': all candidates) [12]",
    ),
}
ENV_CHOICES = {
    "action_mode": ("gripper", "fingers"),
    "dense_obstacle_term": ("proximity", "literal"),
}


def optional(parse):
    def parse_optional(text: str):
        return None if text.lower() == "none" else parse(text)

    parse_optional.__name__ = parse.__name__
    return parse_optional


SCALARS = {int: parse_int, float: float, str: str}


def parse_stage(text: str) -> tuple:
    """'25:collision-penalty=3,obstacle-clearance=0.03' -> (25, {field: value});
    '25@0.8:collision-penalty=3' -> (25, {field: value}, 0.8), a stage that waits
    for a test success of 0.8 (spec.stage_due). A value is a number, or true/false
    for a switch (obstacle-ghost=false)."""
    usage = argparse.ArgumentTypeError(
        "expected EPOCH[@TEST_SUCCESS]:NAME=VALUE[,NAME=VALUE], e.g. 25:collision-penalty=3 "
        f"or 25@0.8:collision-penalty=3, got {text!r}"
    )
    when, sep, assignments = text.partition(":")
    epoch, at, gate = when.partition("@")
    if not sep or not assignments:
        raise usage
    values = {}
    for item in assignments.split(","):
        name, eq, value = (part.strip() for part in item.partition("="))
        if not (name and eq):
            raise usage
        field = name.replace("-", "_")
        if field in values:
            raise argparse.ArgumentTypeError(f"{name} given twice in one stage: {text!r}")
        if value.lower() in ("true", "false"):  # a switch: obstacle-ghost=false
            values[field] = value.lower() == "true"
            continue
        try:
            values[field] = float(value)
        except ValueError:
            raise usage from None
    try:
        begins = parse_int(epoch.strip())
        return (begins, values, float(gate)) if at else (begins, values)
    except (argparse.ArgumentTypeError, ValueError):
        raise usage from None


def add_field_flag(group, name, hint, help_text, choices=None, aliases=()):
    """A flag for a config field of type ``hint`` (int, float, str, bool, X | None, tuple[int, ...])."""
    flags = ["--" + name.replace("_", "-"), *aliases]
    args = typing.get_args(hint)
    if hint is bool:
        group.add_argument(*flags, dest=name, action=argparse.BooleanOptionalAction, help=help_text)
    elif typing.get_origin(hint) is tuple:
        group.add_argument(*flags, dest=name, nargs="+", type=SCALARS[args[0]], help=help_text)
    elif isinstance(hint, types.UnionType) and type(None) in args:
        (inner,) = [a for a in args if a is not type(None)]
        parse = optional(SCALARS[inner])
        group.add_argument(
            *flags, dest=name, type=parse, metavar=inner.__name__.upper(), help=help_text
        )
    elif hint in SCALARS:
        group.add_argument(*flags, dest=name, type=SCALARS[hint], choices=choices, help=help_text)
    else:
        raise TypeError(f"no flag type for {name}: {hint!r}")


def _default_text(name: str) -> str:
    if name in ("reward_min", "reward_max"):
        return ""
    default, paper = getattr(default_config(), name), getattr(paper_config(), name)
    show = lambda v: " ".join(map(str, v)) if isinstance(v, tuple) else str(v)
    if default == paper:
        return f" [{show(default)}]"
    if name == "n_batches":
        return f" [default: {show(default)}, paper: 20 per episode of a cycle, 40 at 2 envs]"
    return f" [default: {show(default)}, paper: {show(paper)}]"


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(
        prog="train.py",
        description=__doc__.split("\n\n")[0],
        argument_default=argparse.SUPPRESS,  # only given options reach ddpg_jax.run
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    run = parser.add_argument_group("run")
    run.add_argument(
        "--scenario", choices=("s1", "s2"), help="s1: no obstacle; s2: moving obstacle [s1]"
    )
    run.add_argument(
        "--reward", choices=("sparse", "dense"), help="eq. 1 or eq. 2 of the paper [sparse]"
    )
    run.add_argument(
        "--preset",
        choices=("default", "paper"),
        help="DDPG hyper-parameters: 'default' (thousands of GPU envs) or 'paper' (the "
        "appendix's S2 set, 2 envs unless --num-envs says; its update-to-data ratio is kept) "
        "[default]",
    )
    run.add_argument(
        "--epochs",
        type=parse_int,
        help="total epochs of the run [default: 100; paper: those of the paper's 5e4 "
        "episodes, 500 at 2 envs and 50 cycles]",
    )
    run.add_argument("--seed", type=parse_int, help="RNG seed [0]")
    run.add_argument(
        "--run-dir", help="where the run's files go [runs/<scenario>-<reward>-<timestamp>]"
    )
    run.add_argument(
        "--resume",
        nargs="?",
        const=True,
        metavar="RUN_DIR",
        help="continue the run in RUN_DIR (or --run-dir) from its last checkpoint; "
        "--epochs sets the new total; besides housekeeping (--time-limit, --save-buffer, "
        "--save-buffer-at-stop, --keep-checkpoints, --jax-cache-dir, --devices), only "
        "--collision-penalty, --obstacle-clearance, --obstacle-block-clearance and "
        "--obstacle-ghost may change (a curriculum; --env point: --action-cost)",
    )
    run.add_argument(
        "--curriculum",
        action="append",
        type=parse_stage,
        metavar="EPOCH[@TEST_SUCCESS]:NAME=VALUE[,NAME=VALUE]",
        help="after epoch EPOCH, train on with these --collision-penalty / "
        "--obstacle-clearance / --obstacle-block-clearance / --obstacle-ghost values "
        "(true/false for the switch; --env point: --action-cost), e.g. "
        "25:collision-penalty=3,obstacle-clearance=0.03 (repeatable; the state and the "
        "buffer carry on, the epoch compiles again); with @TEST_SUCCESS, e.g. 8@0.8:..., "
        "after the first epoch from EPOCH on whose test success reaches it (S2 sparse's "
        "recipe: --curriculum 8@0.8:collision-penalty=3,obstacle-clearance=0.03) [none]",
    )
    run.add_argument(
        "--save-buffer",
        action=argparse.BooleanOptionalAction,
        help="store the replay buffer in each checkpoint (exact resume); a resume keeps "
        "the run's choice unless given",
    )
    run.add_argument(
        "--save-buffer-at-stop",
        action="store_true",
        help="store the replay buffer only in the last checkpoint this command writes "
        "(--time-limit, Ctrl-C or the final epoch): an exact --resume at one buffer write "
        "per piece; not stored in the run, pass it to each piece",
    )
    run.add_argument("--keep-checkpoints", type=parse_int, help="checkpoints kept [3]")
    run.add_argument(
        "--jax-cache-dir",
        help="JAX persistent compilation cache ('none': off) [~/.cache/mjx_fetch_her/jax]",
    )
    run.add_argument(
        "--allow-slow-cpu",
        action="store_true",
        help="without a GPU/TPU, run the requested configuration anyway instead of a small one",
    )
    run.add_argument(
        "--devices",
        type=parse_int,
        help="spread the envs, the HER buffer and each update's batch over the first N local "
        "devices (data parallel, gradients averaged; --num-envs and --batch-size must divide "
        "by N) [all local devices]",
    )
    run.add_argument(
        "--env",
        choices=("fetch", "point"),
        help="'point': the tiny PointReach env (tests, debugging) [fetch]",
    )
    run.add_argument(
        "--time-limit",
        type=float,
        metavar="SECONDS",
        help="stop after the epoch that ends past this wall-clock budget (compile "
        "included), checkpointed; --resume continues [no limit]",
    )
    run.add_argument("--debug-nan-epoch", type=parse_int, help=argparse.SUPPRESS)
    run.add_argument("--debug-nan-params-epoch", type=parse_int, help=argparse.SUPPRESS)

    hints = typing.get_type_hints(DDPGConfig)
    ddpg = parser.add_argument_group("DDPG + HER (DDPGConfig; defaults from --preset)")
    for field in dataclasses.fields(DDPGConfig):
        add_field_flag(
            ddpg,
            field.name,
            hints[field.name],
            DDPG_HELP[field.name] + _default_text(field.name),
            choices=DDPG_CHOICES.get(field.name),
            aliases=DDPG_ALIASES.get(field.name, ()),
        )
    env = parser.add_argument_group("environment (EnvConfig; defaults: its field defaults)")
    for name, (hint, help_text) in ENV_HELP.items():
        add_field_flag(env, name, hint, help_text, choices=ENV_CHOICES.get(name))
    return parser


# ------------------------------------------------------------------ printing


def _si(value: float) -> str:
    for unit, scale in (("G", 1e9), ("M", 1e6), ("k", 1e3)):
        if abs(value) >= scale:
            return f"{value / scale:.3g}{unit}"
    return f"{value:.0f}"


def format_epoch(record: dict, total_epochs: int, has_obstacle: bool) -> str:
    parts = [
        f"epoch {record['epoch']:>{len(str(total_epochs))}}/{total_epochs}",
        f"steps {_si(record['env_steps'])}",
        f"train {record.get('rollout/is_success', float('nan')):.3f}",
        f"test {record.get('test/is_success', float('nan')):.3f}",
    ]
    if "test/lift_success" in record:  # Fetch: the success over targets only a lift reaches
        parts.append(f"lift {record['test/lift_success']:.3f}")
    if has_obstacle:
        parts.append(f"collide {record.get('test/collided', float('nan')):.3f}")
    parts += [
        f"actor {record['loss/actor']:.4g}",
        f"critic {record['loss/critic']:.4g}",
        f"Q {record['q/policy']:.4g}",
        f"{_si(record['env_steps_per_s'])} steps/s",
    ]
    if record.get("health/dropped_episodes", 0) > 0:
        parts.append(
            f"dropped {record['health/dropped_episodes']:.0f} episodes (non-finite physics)"
        )
    return " | ".join(parts)


class Console:
    """Messages and epoch lines on stdout, a tqdm bar over epochs on stderr."""

    def __init__(self, has_obstacle: bool = False):
        self.has_obstacle = has_obstacle
        self.total = 0
        self.bar = None
        self.last_epoch: int | None = None  # the last epoch line printed (its checkpoint saved)

    def message(self, text: str) -> None:
        self._write(text)

    def start(self, first_epoch: int, total_epochs: int) -> None:
        from tqdm import tqdm

        self.total = total_epochs
        self.bar = tqdm(
            total=total_epochs,
            initial=first_epoch,
            unit="epoch",
            file=sys.stderr,
            dynamic_ncols=True,
            disable=None,  # no bar when stderr is not a terminal (log files)
        )

    def epoch(self, record: dict) -> None:
        if self.bar is not None:
            self.bar.update(1)
        self.last_epoch = record["epoch"]
        self._write(format_epoch(record, self.total, self.has_obstacle))

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None

    def _write(self, text: str) -> None:
        from tqdm import tqdm

        tqdm.write(text, file=sys.stdout)
        sys.stdout.flush()


def main(argv: list[str] | None = None) -> int:
    try:
        options = vars(build_parser().parse_args(argv))
    except UsageError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except SystemExit as e:  # --help
        return int(e.code or 0)

    from ddpg_jax import run

    console = Console()
    try:
        setup = run.plan_run(options)
        console.has_obstacle = setup.spec.has_obstacle
        result = run.train(setup, console)
    except run.RunError as e:
        console.close()
        print(f"error: {e}", file=sys.stderr)
        return e.exit_code
    except KeyboardInterrupt:  # outside the epoch loop, whose signals stop it gracefully
        console.close()
        if console.last_epoch is None:
            print("error: interrupted before the first epoch (no new checkpoint)", file=sys.stderr)
        else:
            print(
                f"error: interrupted after the training loop, whose last epoch "
                f"({console.last_epoch}) is checkpointed",
                file=sys.stderr,
            )
        return 130
    console.close()
    if result.stopped_by is not None:
        saved = "checkpoint saved"
        if setup.save_buffer_at_stop and not result.buffer_saved:
            saved += (
                " without the replay buffer: the signal came while it was being written, "
                "so the resume starts from an empty buffer"
            )
        print(
            f"stopped after epoch {result.epoch} ({saved}); continue with: "
            f"python train.py --resume {result.run_dir}"
        )
        return 128 + int(result.stopped_by)
    if result.time_limit_reached:
        print(
            f"time limit reached after epoch {result.epoch} of {setup.spec.epochs} "
            f"(checkpoint saved); continue with: python train.py --resume {result.run_dir}"
        )
        return 0
    if not result.records:  # nothing was left to train
        print(f"done: {result.run_dir} holds epoch {result.epoch} (no epoch trained now)")
        return 0
    last = result.records[-1]
    print(
        f"done: epoch {result.epoch} of {setup.spec.epochs} in {result.run_dir} (test success "
        f"{last['test/is_success']:.3f}, {_si(last['env_steps'])} env steps)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
