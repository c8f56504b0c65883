"""How well a run's critic predicts its own policy's returns, and how much it
tells actions apart.

    python benchmarks/critic_fit.py --run benchmarks/trained/s1-dense-2048envs \\
        --run benchmarks/trained/s1-sparse-2048envs --episodes 64

Rolls each run's deterministic policy on its own env over fresh episodes, with
each episode's own goal (no relabelling), and at every step t records:

- Q(s_t, a_t), the critic at the action taken;
- the return the policy got from there, bootstrapped at the end as the
  critic's targets are (episodes end by time limit, never terminal):
  G_t = r_t + γ G_{t+1}, G_T = Q(s_T, μ(s_T));
- the action spread: the standard deviation of Q(s_t, a) over --actions fixed
  uniform random actions a.

It reports the mean Q and G, the critic's error (RMSE of Q against G), how
much G varies over states, and the mean action spread. Where the spread is
small against the error, the critic's ranking of actions is mostly noise,
which is the dense runs' suspected limit (NOTES.md, v13 outcome).
"""

from __future__ import annotations

import json
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
import mjx_fetch  # noqa: E402, F401  (XLA's CPU flags, before JAX starts)
from benchmarks.policy_motion import load_runs, run_parser  # noqa: E402


def summarise(q: np.ndarray, rewards: np.ndarray, spread: np.ndarray, gamma: float) -> dict:
    """Fit figures from Q(s_t, a_t) (T + 1, E), rewards r_t (T, E) and spreads (T + 1, E).

    Step T's Q is the bootstrap only; the figures average over steps 0..T-1.
    """
    q, rewards, spread = (np.asarray(x, np.float64) for x in (q, rewards, spread))
    returns = np.empty_like(q)
    returns[-1] = q[-1]
    for t in range(len(rewards) - 1, -1, -1):
        returns[t] = rewards[t] + gamma * returns[t + 1]
    q, returns, spread = q[:-1], returns[:-1], spread[:-1]
    rmse = float(np.sqrt(np.mean((q - returns) ** 2)))
    action_spread = float(spread.mean())
    return {
        "steps": int(q.size),
        "gamma": gamma,
        "q_mean": float(q.mean()),
        "return_mean": float(returns.mean()),
        "return_std_over_states": float(returns.std()),
        "critic_rmse": rmse,
        "action_spread": action_spread,
        "action_spread_over_rmse": action_spread / rmse if rmse > 0 else float("inf"),
    }


def record(policy, episodes: int, seed: int, n_actions: int):
    """(Q taken (T + 1, E), rewards (T, E), action spread (T + 1, E)) of a loaded run."""
    import jax
    import jax.numpy as jnp

    from ddpg_jax.evaluation import policy_controller, record_episodes
    from ddpg_jax.training import networks_for

    env, networks = policy.env, networks_for(policy.env, policy.spec.ddpg)
    act = policy_controller(networks, policy.actor_params, policy.normalizer)
    random_actions = jax.random.uniform(
        jax.random.PRNGKey(seed + 1), (n_actions, env.action_size), minval=-1.0, maxval=1.0
    )

    def q(obs, action):
        return networks.q_value(
            policy.critic_params, policy.normalizer, obs["observation"], obs["desired_goal"], action
        )

    def frame(state):
        obs = state.obs
        taken = q(obs, act(obs))
        others = jax.vmap(lambda a: q(obs, jnp.broadcast_to(a, taken.shape + a.shape)))(
            random_actions
        )  # (K, E)
        return taken, state.reward, others.std(axis=0)

    taken, rewards, spread = record_episodes(env, act, episodes, seed, frame)
    return taken, rewards[1:], spread  # frame t + 1 holds the reward of step t


def main(argv=None):
    p = run_parser(__doc__)
    p.add_argument("--actions", type=int, default=16, help="random actions for the spread")
    args = p.parse_args(argv)
    if args.actions < 2:
        p.error("--actions must be at least 2")
    policies = load_runs(p, args)
    results = {}
    for run_dir, policy in zip(args.run, policies, strict=True):
        gamma = policy.spec.ddpg.discount(policy.env.episode_length)
        results[run_dir] = {
            **summarise(*record(policy, args.episodes, args.seed, args.actions), gamma),
            "epoch": policy.epoch,
        }
    print(json.dumps(results, indent=1))


if __name__ == "__main__":
    main()
