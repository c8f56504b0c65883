"""How forgiving is each physics to a grasp? The scripted expert, perturbed.

    python benchmarks/grasp_robustness.py --episodes 256 \
        --variants xml dt0.008x5 contacts12 dt0.008x5,contacts12 \
        --grip 1 0.5 0.25 --noise 0 1

S1, the same fresh episodes for each physics variant (physics_variants.py's
names). The expert closes its fingers with command ``-grip`` instead of -1
(a partial close, as a policy that has not learnt to squeeze gives), and with
``--noise 1`` its actions go through training's behaviour noise
(``ddpg_jax.exploration``, the default preset's Gaussian 0.2 and 30% random
actions), the episodes HER learns the lift from. For each case: success, the
share of episodes whose block rose 5 cm above its start at some step
(lifted), and the share of those that ended back within 1 cm of the table
(dropped).

A physics on which the same perturbed expert lifts less, or drops more, gives
a learning policy fewer lifts to learn from (NOTES v40).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from ddpg_jax.config import default_config  # noqa: E402
from ddpg_jax.exploration import init_noise_state, make_explore  # noqa: E402
from mjx_fetch import EnvConfig, FetchPickAndPlace, expert_action  # noqa: E402
from mjx_fetch.config import PHYSICS_VARIANTS as VARIANTS  # noqa: E402

LIFTED = 0.05  # m above the block's start height: lifted
DROPPED = 0.01  # m: a lifted block this close to its start height at the end fell back


def make_rollout(env: FetchPickAndPlace, episodes: int):
    """Jitted ``(key, grip, noisy) -> (success, lifted, dropped)``, each (episodes,) bool;
    grip and noisy are traced, so one program serves every case."""
    explore = make_explore(default_config())

    def run(key, grip, noisy):
        k_reset, k_noise = jax.random.split(key)
        state = jax.vmap(env.reset)(jax.random.split(k_reset, episodes))
        z0 = state.obs["achieved_goal"][:, 2]

        def step(carry, k):
            state, noise, top = carry
            obs = state.obs
            action = expert_action(obs["observation"], obs["desired_goal"], env.action_size)
            fingers = jnp.where(action[:, 3:] < 0, -grip, action[:, 3:])
            action = jnp.concatenate([action[:, :3], fingers], axis=-1)
            behaviour, noise = explore(k, action, noise)
            action = jnp.where(noisy, behaviour, action)
            state = jax.vmap(env.step)(state, action)
            top = jnp.maximum(top, state.obs["achieved_goal"][:, 2])
            return (state, noise, top), None

        noise = init_noise_state(episodes, env.action_size)
        keys = jax.random.split(k_noise, env.episode_length)
        (final, _, top), _ = jax.lax.scan(step, (state, noise, z0), keys)
        lifted = top - z0 > LIFTED
        dropped = lifted & (final.obs["achieved_goal"][:, 2] - z0 < DROPPED)
        return final.metrics["is_success"] > 0, lifted, dropped

    return jax.jit(run)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--episodes", type=int, default=256)
    p.add_argument(
        "--variants",
        nargs="+",
        choices=list(VARIANTS),
        default=["xml", "contacts12", "dt0.008x5,contacts12"],  # contacts12: EnvConfig's
    )
    p.add_argument("--grip", type=float, nargs="+", default=[1.0, 0.5, 0.25])
    p.add_argument("--noise", type=int, nargs="+", choices=(0, 1), default=[0, 1])
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", help="write the rows as JSON here")
    args = p.parse_args(argv)
    if args.episodes < 1 or any(not 0 < g <= 1 for g in args.grip):
        p.error("--episodes must be >= 1 and each --grip in (0, 1]")
    rows = []
    for name in args.variants:
        env = FetchPickAndPlace(EnvConfig(scenario="s1", **VARIANTS[name]))
        rollout = make_rollout(env, args.episodes)
        for grip in args.grip:
            for noisy in args.noise:
                t0 = time.perf_counter()
                success, lifted, dropped = jax.device_get(
                    rollout(jax.random.PRNGKey(args.seed), jnp.float32(grip), jnp.bool_(noisy))
                )
                row = {
                    "variant": name,
                    "grip": grip,
                    "noise": bool(noisy),
                    "success": float(np.mean(success)),
                    "lifted": float(np.mean(lifted)),
                    "dropped_of_lifted": float(np.sum(dropped) / max(1, np.sum(lifted))),
                    "seconds": round(time.perf_counter() - t0, 1),
                }
                rows.append(row)
                print(json.dumps(row), flush=True)
    print(
        f"| physics | grip | noise | success % | lifted % | dropped % of lifted | ({args.episodes} episodes) |"
    )
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        print(
            f"| {r['variant']} | {r['grip']:g} | {'yes' if r['noise'] else 'no'} | "
            f"{100 * r['success']:.1f} | {100 * r['lifted']:.1f} | "
            f"{100 * r['dropped_of_lifted']:.1f} | |"
        )
    if args.out:
        with open(args.out, "w") as f:
            json.dump(rows, f, indent=1)


if __name__ == "__main__":
    main()
