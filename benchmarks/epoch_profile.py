"""Where a training cycle's time goes: physics, rollout, updates, buffer.

Each term is timed on the real code, compiled once, best of --repeats calls:

* physics:  reset + T vmapped env steps with random actions (env_throughput);
* rollout:  the training rollout, physics plus actor and exploration noise
  (ddpg_jax.rollout with the config's exploration);
* epoch:    ddpg_jax.training.make_train_epoch, per cycle;
* epoch@1:  the same epoch with n_batches = 1.

Each term is printed (and written to --out, marked incomplete) as soon as it
is measured, so a run stopped by a time limit keeps what it measured, and
``--resume PARTIAL.json`` measures only the terms that file lacks (same
shape and card, else an error), e.g. the two epochs after a call that had
time for the physics and the rollout only.

From these: updates = (epoch - epoch@1) · n_batches / (n_batches - 1), one
update's cost (HER sampling included), and the rest (buffer insertion,
normaliser update, the first update) = epoch@1 - rollout - one update.

    python benchmarks/epoch_profile.py --scenario s1 --num-envs 4096 --n-batches 1000
    python benchmarks/epoch_profile.py --num-envs 4 --steps 5 --n-batches 3 \\
        --batch-size 16 --buffer-size 400 --n-cycles 1 --repeats 1      # CPU smoke
    python benchmarks/epoch_profile.py ... --resume profile.json       # the rest
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import time

import jax

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from benchmarks.env_throughput import best_time, measure_mjx  # noqa: E402
from ddpg_jax.config import preset  # noqa: E402
from ddpg_jax.exploration import make_explore  # noqa: E402
from ddpg_jax.rollout import make_rollout  # noqa: E402
from ddpg_jax.spec import reward_bounds  # noqa: E402
from ddpg_jax.training import init_train_state, make_train_epoch, networks_for  # noqa: E402
from mjx_fetch import EnvConfig, FetchPickAndPlace  # noqa: E402
from mjx_fetch.config import PHYSICS_VARIANTS  # noqa: E402


def time_epoch(env, config, repeats: int) -> tuple[float, float]:
    """(compile s, best seconds per cycle) of the jitted training epoch."""
    train_epoch = make_train_epoch(env, config, donate=True)
    state = init_train_state(jax.random.PRNGKey(0), env, config)
    return time_donating_epoch(train_epoch, state, config.n_cycles, repeats)


def time_donating_epoch(train_epoch, state, n_cycles: int, repeats: int) -> tuple[float, float]:
    """(compile s, best seconds per cycle) of ``train_epoch(state) -> (state, metrics)``.

    Each call donates the state it is given, so the next call takes the one
    it returned.
    """
    holder = {"ts": state}

    def call(_):
        holder["ts"], metrics = train_epoch(holder["ts"])
        return metrics

    first, best = best_time(call, repeats)
    return first - best, best / n_cycles


# A profile written before its shape named the physics was measured on the
# defaults of then: 0.008 s x 5 with the 12-contact cap.
SHAPE_BEFORE_PHYSICS = {
    k: PHYSICS_VARIANTS["dt0.008x5,contacts12"][k] for k in ("timestep", "max_contact_points")
}


def shape(env_config: EnvConfig, config) -> dict:
    """What a profile is measured for: a partial one resumes only on the same."""
    return {
        "device": jax.devices()[0].device_kind,
        "scenario": env_config.scenario,
        "num_envs": config.num_envs,
        "episode_length": env_config.episode_length,
        "n_batches": config.n_batches,
        "batch_size": config.batch_size,
        "compute_dtype": config.compute_dtype,
        "timestep": env_config.timestep,  # None: the scene file's
        "max_contact_points": env_config.max_contact_points,
    }


def resumable(known: dict, here: dict) -> str | None:
    """Why the partial profile ``known`` cannot resume on ``here`` (a ``shape``), or None."""
    if known.get("complete"):
        return "that profile is complete already"
    known = {**SHAPE_BEFORE_PHYSICS, **known}
    differ = [f"{k} {known.get(k)!r} (here {v!r})" for k, v in here.items() if known.get(k) != v]
    return "measured for another shape or card: " + ", ".join(differ) if differ else None


def profile(
    env_config: EnvConfig, config, repeats: int, progress=None, known: dict | None = None
) -> dict:
    """The four timings and the terms derived from them (seconds per cycle).

    ``progress(term, result)``, if given, is called after each timing with the
    partial result so far (``"complete": False``), so that a run cut short by
    a time limit still leaves what it measured. ``known``, an earlier partial
    result that ``resumable`` accepts, gives the timings it holds, and only
    the others are measured.
    """
    env = FetchPickAndPlace(env_config)
    n, t = config.num_envs, env.episode_length
    result = {**shape(env_config, config), "complete": False}
    if known:
        names = ("physics_s", "rollout_s", "epoch_compile_s", "cycle_s", "resumed_from")
        result.update({k: known[k] for k in names if k in known})

    def measured(term: str, **values) -> None:
        result.update(values)
        if progress is not None:
            progress(term, dict(result))

    if "physics_s" not in result:
        physics = measure_mjx(env_config.scenario, n, t, repeats, **_physics_overrides(env_config))
        measured("physics", physics_s=n * t / physics["env_steps_per_s"])
    if "rollout_s" not in result:
        rollout = jax.jit(
            make_rollout(env, networks_for(env, config), make_explore(config)),
            static_argnums=(3,),
        )
        fresh = init_train_state(jax.random.PRNGKey(0), env, config)
        actor_params, normalizer = fresh.actor_params, fresh.normalizer
        del fresh  # free its buffer before the epochs allocate theirs
        _, rollout_s = best_time(
            lambda i: rollout(actor_params, normalizer, jax.random.PRNGKey(i), n).episodes,
            repeats,
        )
        measured("rollout", rollout_s=rollout_s)
    if "cycle_s" not in result:
        epoch_compile, epoch_s = time_epoch(env, config, repeats)
        measured("epoch", epoch_compile_s=epoch_compile, cycle_s=epoch_s)
    _, epoch1_s = time_epoch(env, dataclasses.replace(config, n_batches=1), repeats)
    result.update(
        derive(
            result["physics_s"],
            result["rollout_s"],
            result["cycle_s"],
            epoch1_s,
            config.n_batches,
            n * t,
        ),
        complete=True,
    )
    return result


def derive(
    physics_s: float,
    rollout_s: float,
    cycle_s: float,
    cycle_1_batch_s: float,
    n_batches: int,
    env_steps: int,
) -> dict:
    """The profile's terms (seconds per cycle) from the four timings.

    Updates cost (cycle - cycle@1) / (n_batches - 1) each (NaN when
    n_batches is 1); the rest is cycle@1 - rollout - one update.
    """
    per_update = (cycle_s - cycle_1_batch_s) / (n_batches - 1) if n_batches > 1 else float("nan")
    return {
        "physics_s": physics_s,
        "rollout_s": rollout_s,
        "cycle_s": cycle_s,
        "cycle_1_batch_s": cycle_1_batch_s,
        "updates_s": per_update * n_batches,
        "update_ms": 1000 * per_update,
        "rest_s": cycle_1_batch_s - rollout_s - (per_update if n_batches > 1 else 0.0),
        "training_env_steps_per_s": env_steps / cycle_s,
        "pure_env_steps_per_s": env_steps / physics_s,
    }


def _physics_overrides(env_config: EnvConfig) -> dict:
    """The env's physics fields, None ("the XML's") included, for measure_mjx."""
    names = ("timestep", "solver_iterations", "solver_ls_iterations", "max_contact_points")
    return {k: getattr(env_config, k) for k in names}


def print_table(r: dict) -> None:
    cycle = r["cycle_s"]
    print(
        f"\n{r['device']}, {r['scenario']}, {r['num_envs']} envs x T={r['episode_length']}, "
        f"{r['n_batches']} updates of batch {r['batch_size']} ({r['compute_dtype']}) per cycle; "
        f"epoch compile {r['epoch_compile_s']:.1f} s"
    )
    print("| term | s per cycle | share of the cycle |")
    print("|---|---|---|")
    rows = [
        ("physics (random actions)", r["physics_s"]),
        ("rollout (physics + actor + noise)", r["rollout_s"]),
        (f"updates ({r['update_ms']:.3f} ms each, sampling incl.)", r["updates_s"]),
        ("rest (buffer insert, normaliser, 1st update)", r["rest_s"]),
        ("whole cycle", cycle),
    ]
    for name, seconds in rows:
        print(f"| {name} | {seconds:.3f} | {100 * seconds / cycle:.0f}% |")
    print(
        f"training {r['training_env_steps_per_s']:,.0f} env-steps/s = "
        f"{100 * r['training_env_steps_per_s'] / r['pure_env_steps_per_s']:.0f}% of the pure "
        f"env's {r['pure_env_steps_per_s']:,.0f}"
    )


def parser(description: str) -> argparse.ArgumentParser:
    """The run's shape: scenario, preset and the sizes that override it (also compile_cost.py)."""
    p = argparse.ArgumentParser(
        description=description, formatter_class=argparse.RawTextHelpFormatter
    )
    p.add_argument("--scenario", default="s1", choices=["s1", "s2"])
    p.add_argument("--reward", default="sparse", choices=["sparse", "dense"])
    p.add_argument("--preset", default="default", choices=["default", "paper"])
    p.add_argument("--num-envs", type=int, default=4096)
    p.add_argument("--steps", type=int, default=100, help="episode length T")
    p.add_argument("--n-batches", type=int, help="updates per cycle [preset's]")
    p.add_argument("--batch-size", type=int, help="[preset's]")
    p.add_argument("--buffer-size", type=int, help="transitions [preset's]")
    p.add_argument("--n-cycles", type=int, default=2, help="cycles per timed epoch")
    p.add_argument("--timestep", type=float, help="physics timestep override (s)")
    p.add_argument(
        "--compute-dtype",
        choices=["float32", "bfloat16"],
        help="the networks' matmul dtype (DDPGConfig.compute_dtype) [preset's]",
    )
    p.add_argument("--out", help="write the result as JSON here")
    return p


def configs(p: argparse.ArgumentParser, args) -> tuple[EnvConfig, object]:
    """(EnvConfig, DDPGConfig) from ``parser``'s arguments; bad values end in p.error."""
    for name in ("num_envs", "steps", "n_cycles"):
        if getattr(args, name) < 1:
            p.error(f"--{name.replace('_', '-')} must be positive")
    env_config = EnvConfig(
        scenario=args.scenario,
        reward=args.reward,
        episode_length=args.steps,
        **({} if args.timestep is None else {"timestep": args.timestep}),
    )
    overrides = {
        "num_envs": args.num_envs,
        "n_cycles": args.n_cycles,
        **reward_bounds("fetch", env_config),
    }
    for name in ("n_batches", "batch_size", "buffer_size", "compute_dtype"):
        if getattr(args, name) is not None:
            overrides[name] = getattr(args, name)
    try:
        config = preset(args.preset, **overrides)
        config.capacity_episodes(args.steps)
    except ValueError as e:
        p.error(str(e))
    return env_config, config


def main(argv=None):
    p = parser(__doc__)
    p.add_argument("--repeats", type=int, default=2)
    p.add_argument(
        "--resume",
        metavar="PARTIAL_JSON",
        help="an earlier run's --out (same flags, same card): measure only the terms it "
        "lacks; the result goes to --out, else back to this file",
    )
    args = p.parse_args(argv)
    if args.repeats < 1:
        p.error("--repeats must be positive")
    env_config, config = configs(p, args)
    known = None
    if args.resume:
        try:
            with open(args.resume) as f:
                known = json.load(f)
        except (OSError, ValueError) as e:
            p.error(f"--resume {args.resume}: {e}")
        why = resumable(known, shape(env_config, config))
        if why:
            p.error(f"--resume {args.resume}: {why}")
        known.setdefault("resumed_from", args.resume)
        args.out = args.out or args.resume
    start = time.perf_counter()

    def progress(term: str, partial: dict) -> None:
        seconds = {k: round(v, 4) for k, v in partial.items() if k.endswith("_s")}
        print(f"[{time.perf_counter() - start:6.1f} s] {term} measured: {seconds}", flush=True)
        if args.out:
            write_json(partial, args.out)

    report(profile(env_config, config, args.repeats, progress, known), args.out, print_table)


def write_json(result: dict, out: str) -> None:
    with open(out, "w") as f:
        json.dump(result, f, indent=1)


def report(result: dict, out: str | None, table) -> None:
    """Writes ``result`` as JSON to ``out`` (if given), then prints ``table(result)``."""
    if out:
        write_json(result, out)
    table(result)


if __name__ == "__main__":
    main()
