"""Where one physics substep goes: MJX's pipeline stage by stage, per env.

    python benchmarks/stage_cost.py [--scenario s2] [--envs 4096] [--time] [--repeats 20]

Each stage of ``mjx.step`` (kinematics, collision, constraint assembly, the
solver, the integrator, ...) is jitted and vmapped on its own over ``--envs``
envs, on a mid-episode state (reset, then a few random control steps). Reported
per stage: XLA's flops and bytes accessed per env (device-independent for
flops; bytes follow the backend's fusion) and, with ``--time``, its wall time
on the current device (median of ``--repeats`` calls). The last rows are one
whole ``mjx.step`` and one control step of the env (its substeps, the
collision flag and the observation), so that the stages' sum can be checked
against the whole.

Timing stages apart adds a round trip of the data through memory at each
stage boundary that the fused step does not pay: the stage times add up to
more than the whole step. Their ratios are what to read.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

import jax
import jax.numpy as jnp
from mujoco import mjx
from mujoco.mjx._src import collision_driver, constraint, forward, smooth, solver

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from mjx_fetch import EnvConfig, FetchPickAndPlace  # noqa: E402


def stages(m) -> dict:
    """name -> (Data -> Data), in the order mjx.step runs them (MJX 3.3's forward)."""

    def camlight_tendon(d):
        return smooth.tendon(m, smooth.camlight(m, d))

    def crb_factor(d):
        return smooth.factor_m(m, smooth.tendon_armature(m, smooth.crb(m, d)))

    def actuation_acceleration(d):
        return forward.fwd_acceleration(m, forward.fwd_actuation(m, d))

    return {
        "kinematics": lambda d: smooth.kinematics(m, d),
        "com_pos": lambda d: smooth.com_pos(m, d),
        "camlight + tendon": camlight_tendon,
        "crb + factor_m": crb_factor,
        "collision": lambda d: collision_driver.collision(m, d),
        "make_constraint": lambda d: constraint.make_constraint(m, d),
        "transmission": lambda d: smooth.transmission(m, d),
        "fwd_velocity (com_vel, passive, rne)": lambda d: forward.fwd_velocity(m, d),
        "actuation + acceleration": actuation_acceleration,
        "solver.solve": lambda d: solver.solve(m, d),
        "integrate (implicitfast)": lambda d: forward.implicit(m, d),
    }


def mid_episode_state(env: FetchPickAndPlace, num_envs: int, steps: int, seed: int = 0):
    """(states, compiled vmapped env.step): a batch after ``steps`` random control steps."""
    keys = jax.random.split(jax.random.PRNGKey(seed), num_envs + 1)
    state = jax.jit(jax.vmap(env.reset))(keys[1:])
    action = jnp.zeros((num_envs, env.action_size), jnp.float32)
    step = jax.jit(jax.vmap(env.step)).lower(state, action).compile()
    for k in jax.random.split(keys[0], steps):
        action = jax.random.uniform(k, (num_envs, env.action_size), minval=-1.0, maxval=1.0)
        state = step(state, action)
    return state, step


def cost(compiled) -> tuple[float, float]:
    analysis = compiled.cost_analysis()
    analysis = analysis[0] if isinstance(analysis, list) else analysis
    return analysis.get("flops", 0.0), analysis.get("bytes accessed", 0.0)


def median_seconds(fn, args, repeats: int) -> float:
    jax.block_until_ready(fn(*args))  # warm
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(fn(*args))
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def profile(env: FetchPickAndPlace, num_envs: int, *, timed: bool, repeats: int, warm_steps: int):
    """Rows of (name, flops/env, bytes/env, seconds or None) for each stage and the wholes."""
    state, env_step = mid_episode_state(env, num_envs, warm_steps)
    m = env.mjx_model
    # Data as the solver sees it: positions, velocities and constraints of this state.
    data = jax.jit(jax.vmap(lambda d: mjx.forward(m, d)))(state.data)
    rows = []

    def add(name, compiled, args):
        flops, nbytes = cost(compiled)
        seconds = median_seconds(compiled, args, repeats) if timed else None
        rows.append((name, flops / num_envs, nbytes / num_envs, seconds))
        print(f"  {name}: done", file=sys.stderr, flush=True)

    named = [*stages(m).items(), ("mjx.step (one substep, all stages)", lambda d: mjx.step(m, d))]
    for name, fn in named:
        add(name, jax.jit(jax.vmap(fn)).lower(data).compile(), (data,))
    action = jnp.zeros((num_envs, env.action_size), jnp.float32)
    add(f"env.step ({env.n_substeps} substeps + obs)", env_step, (state, action))
    return rows


def table(rows, num_envs: int, timed: bool) -> str:
    stage_rows = rows[:-2]
    total_flops = sum(r[1] for r in stage_rows) or 1.0
    total_time = sum(r[3] for r in stage_rows) if timed else None
    head = "| stage | flops / env | share | bytes / env |"
    rule = "|---|---|---|---|"
    if timed:
        head += f" ms @ {num_envs} envs | share of stage time |"
        rule += "---|---|"
    lines = [head, rule]
    for i, (name, flops, nbytes, seconds) in enumerate(rows):
        whole = i >= len(stage_rows)
        share = "" if whole else f"{100 * flops / total_flops:.0f}%"
        line = f"| {name} | {flops:,.0f} | {share} | {nbytes:,.0f} |"
        if timed:
            tshare = "" if whole else f"{100 * seconds / total_time:.0f}%"
            line += f" {1e3 * seconds:.3f} | {tshare} |"
        lines.append(line)
    return "\n".join(lines)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--scenario", choices=("s1", "s2"), default="s2")
    p.add_argument("--envs", type=int, default=4096)
    p.add_argument("--time", action="store_true", help="also time each stage on this device")
    p.add_argument("--repeats", type=int, default=20, help="--time: timed calls per stage")
    p.add_argument("--warm-steps", type=int, default=10, help="random control steps before")
    args = p.parse_args(argv)
    if args.envs < 1 or args.repeats < 1 or args.warm_steps < 0:
        p.error("--envs and --repeats must be >= 1, --warm-steps >= 0")
    env = FetchPickAndPlace(EnvConfig(scenario=args.scenario))
    print(
        f"{args.scenario}, {args.envs} envs, {jax.devices()[0].device_kind} ({jax.default_backend()})",
        flush=True,
    )
    rows = profile(
        env, args.envs, timed=args.time, repeats=args.repeats, warm_steps=args.warm_steps
    )
    print(table(rows, args.envs, args.time), flush=True)


if __name__ == "__main__":
    main()
