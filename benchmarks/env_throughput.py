"""Env-steps/s of the MJX env against the number of envs, and of the reference.

Each MJX measurement is one jitted function: reset N envs, then a lax.scan of
T steps with uniform random actions. The first call is timed as compile+run,
then the best of --repeats calls gives the steady rate. The reference
(Gymnasium-Robotics FetchPickAndPlace-v4, CPU MuJoCo) runs in one process
and, with AsyncVectorEnv, on all cores of the same machine, so that the ratio
is measured in one run.

    python benchmarks/env_throughput.py --envs 1024 4096 16384 --out results.json
    python benchmarks/env_throughput.py --variant dt0.008x5,contacts12   # another physics
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import jax

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from mjx_fetch import EnvConfig, FetchPickAndPlace  # noqa: E402
from mjx_fetch.config import PHYSICS_VARIANTS, XML_PHYSICS  # noqa: E402


def make_random_rollout(env: FetchPickAndPlace, num_envs: int, steps: int):
    @jax.jit
    def rollout(key):
        k_reset, k_act = jax.random.split(key)
        state = jax.vmap(env.reset)(jax.random.split(k_reset, num_envs))

        def body(state, k):
            a = jax.random.uniform(k, (num_envs, env.action_size), minval=-1.0, maxval=1.0)
            state = jax.vmap(env.step)(state, a)
            return state, state.metrics["collided"].mean()

        state, collided = jax.lax.scan(body, state, jax.random.split(k_act, steps))
        return state.obs["observation"].sum(), collided[-1]

    return rollout


def best_time(fn, repeats: int) -> tuple[float, float]:
    """(first call incl. compile, best of ``repeats`` later calls), seconds.

    ``fn(i)`` runs call i (i = 0 first) and returns something to block on.
    """
    t0 = time.perf_counter()
    jax.block_until_ready(fn(0))
    first = time.perf_counter() - t0
    times = []
    for i in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(fn(i + 1))
        times.append(time.perf_counter() - t0)
    return first, min(times)


def measure_mjx(
    scenario: str, num_envs: int, steps: int, repeats: int, xml_path=None, **env_overrides
) -> dict:
    """Compile+run time of the first call, then the best of ``repeats`` calls;
    ``env_overrides`` are further EnvConfig fields (physics variants), ``xml_path``
    another scene file (None: the project's)."""
    config = EnvConfig(scenario=scenario, episode_length=steps, **env_overrides)
    env = FetchPickAndPlace(config, xml_path=xml_path)
    rollout = make_random_rollout(env, num_envs, steps)
    first, best = best_time(lambda i: rollout(jax.random.PRNGKey(i)), repeats)
    return {
        "backend": "mjx",
        "scenario": scenario,
        "xml": None if xml_path is None else str(xml_path),
        "physics": {k: getattr(config, k) for k in XML_PHYSICS},  # its physics fields
        "num_envs": num_envs,
        "steps": steps,
        "substeps": env.n_substeps,
        "compile_s": round(first - best, 2),
        "run_s": round(best, 4),
        "env_steps_per_s": num_envs * steps / best,
    }


def _reference_worker_env():
    from mjx_fetch.reference import make_reference_env

    return make_reference_env(episode_length=50)


def measure_reference(seconds: float, workers: int) -> dict:
    import gymnasium as gym

    if workers <= 1:
        env = _reference_worker_env()
        env.reset(seed=0)
        n, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < seconds:
            _, _, term, trunc, _ = env.step(env.action_space.sample())
            n += 1
            if term or trunc:
                env.reset()
        rate = n / (time.perf_counter() - t0)
    else:
        venv = gym.vector.AsyncVectorEnv([_reference_worker_env] * workers, context="spawn")
        venv.reset(seed=0)
        n, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < seconds:
            venv.step(venv.action_space.sample())
            n += workers
        rate = n / (time.perf_counter() - t0)
        venv.close()
    return {"backend": "gymnasium", "workers": workers, "env_steps_per_s": rate}


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--envs", type=int, nargs="+", default=[1024, 4096, 16384])
    p.add_argument("--scenarios", nargs="+", default=["s1", "s2"], choices=["s1", "s2"])
    p.add_argument("--steps", type=int, default=100, help="steps per rollout (T)")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--reference-seconds", type=float, default=10.0, help="0 skips the reference")
    p.add_argument("--reference-workers", type=int, default=os.cpu_count())
    p.add_argument("--xml", help="another scene file to time (default: the project's)")
    p.add_argument(
        "--variant",
        choices=list(PHYSICS_VARIANTS),
        help="a named physics of mjx_fetch/config.py (default: EnvConfig's)",
    )
    p.add_argument("--out", help="write all rows as JSON here")
    args = p.parse_args(argv)
    if any(n < 1 for n in args.envs) or args.steps < 1 or args.repeats < 1:
        p.error("--envs, --steps and --repeats must be positive")

    rows = []
    if args.reference_seconds > 0:  # first, before this process starts a JAX runtime
        for workers in (1, args.reference_workers):
            rows.append(measure_reference(args.reference_seconds, workers))
            print(rows[-1], flush=True)
    print(f"jax {jax.__version__} on {jax.devices()[0].device_kind}", flush=True)
    physics = PHYSICS_VARIANTS[args.variant] if args.variant else {}
    for scenario in args.scenarios:
        for n in args.envs:
            rows.append(
                measure_mjx(scenario, n, args.steps, args.repeats, xml_path=args.xml, **physics)
            )
            print(rows[-1], flush=True)
    if args.out:
        with open(args.out, "w") as f:
            json.dump({"device": jax.devices()[0].device_kind, "rows": rows}, f, indent=1)

    ref_all = max((r["env_steps_per_s"] for r in rows if r["backend"] == "gymnasium"), default=None)
    print(
        "\n| backend | scenario | envs / workers | env-steps/s | x reference (all cores) | compile s |"
    )
    print("|---|---|---|---|---|---|")
    for r in rows:
        ratio = f"{r['env_steps_per_s'] / ref_all:.1f}" if ref_all else "-"
        if r["backend"] == "gymnasium":
            print(
                f"| gymnasium | s1 | {r['workers']} | {r['env_steps_per_s']:,.0f} | {ratio} | - |"
            )
        else:
            print(
                f"| mjx | {r['scenario']} | {r['num_envs']} | {r['env_steps_per_s']:,.0f} | "
                f"{ratio} | {r['compile_s']} |"
            )


if __name__ == "__main__":
    main()
