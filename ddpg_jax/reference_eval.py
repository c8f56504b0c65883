"""An S1 policy on the reference: Gymnasium-Robotics FetchPickAndPlace-v4 on CPU MuJoCo.

The MJX env's first 25 observation entries are the reference's, in its order,
and its 4-D "gripper" actions are the reference's, so a policy trained in MJX
on S1 runs there unchanged: the observation is normalised with the
checkpoint's normaliser and the actor (jitted, on the CPU) gives the
deterministic action. S2 runs (34-D observations, an obstacle the reference
lacks) and 5-D "fingers" runs are refused.

Episode ``i`` resets the reference with seed ``reference_seed(seed, i)``; an
episode lasts the run's T steps and its outcome is the reference's
``info["is_success"]`` after the last one (block within 5 cm of the target).
"""

from __future__ import annotations

import contextlib
import io
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ddpg_jax import evaluation, trained
from ddpg_jax.spec import RunError, RunSpec

DEFAULT_EPISODES = 300
REFERENCE_OBSERVATION_SIZE = 25
REFERENCE_DISTANCE_THRESHOLD = 0.05


def check_reference_compatible(spec: RunSpec) -> None:
    """Raises RunError unless the run's policy can act in the reference env."""
    if spec.env != "fetch":
        raise RunError(f"--backend gymnasium needs a Fetch run, this is a {spec.env!r} run")
    config = spec.env_config
    if config.get("scenario") != "s1":
        raise RunError(
            f"--backend gymnasium runs S1 policies only: this run is {config.get('scenario')!r} "
            "(the reference FetchPickAndPlace-v4 has no obstacle and its observation has 25 "
            "entries, not 34)"
        )
    if config.get("action_mode") != "gripper":
        raise RunError(
            f"--backend gymnasium needs 4-D actions (action_mode 'gripper'): this run uses "
            f"{config.get('action_mode')!r} ({5 if config.get('action_mode') == 'fingers' else '?'}-D "
            "actions); the reference drives both fingers with one command"
        )


def reference_seed(seed: int, episode: int) -> int:
    """The reset seed of reference episode ``episode`` under evaluation seed ``seed``."""
    return int(np.random.SeedSequence([seed, evaluation.EVAL_STREAM, episode]).generate_state(1)[0])


def make_actor(policy: trained.PolicyCheckpoint) -> Callable:
    """(observation (25,), goal (3,)) numpy -> action (4,) numpy, jitted on the CPU."""
    import jax

    from ddpg_jax.training import networks_for

    cpu = jax.devices("cpu")[0]
    networks = networks_for(policy.env, policy.spec.ddpg)
    params = jax.device_put((policy.actor_params, policy.normalizer), cpu)
    act = jax.jit(lambda p, obs, goal: networks.policy(p[0], p[1], obs, goal))

    def actor(observation, goal):
        with jax.default_device(cpu):
            obs = np.asarray(observation, np.float32)
            goal = np.asarray(goal, np.float32)
            return np.asarray(act(params, obs, goal), np.float64)

    return actor


def evaluate_reference(
    policy: trained.PolicyCheckpoint,
    episodes: int = DEFAULT_EPISODES,
    *,
    seed: int = 0,
    progress: Callable | None = None,
) -> dict:
    """Success of ``policy`` on FetchPickAndPlace-v4 over ``episodes`` episodes of T steps."""
    check_reference_compatible(policy.spec)
    evaluation.check_counts(episodes, 1)
    from mjx_fetch import reference

    length = policy.spec.episode_length
    try:
        # gymnasium-robotics prints a notice about other envs on import.
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
            env = reference.make_reference_env(episode_length=length)
    except ImportError as e:
        raise RunError(str(e)) from None
    actor = make_actor(policy)
    success = np.zeros(episodes, np.float32)
    distance = np.zeros(episodes, np.float64)
    bar = (progress or evaluation._no_bar)(range(episodes), desc="gymnasium", unit="episode")
    start_time = time.perf_counter()
    try:
        obs, _ = env.reset(seed=reference_seed(seed, 0))
        if obs["observation"].shape != (REFERENCE_OBSERVATION_SIZE,):
            raise RunError(f"the reference's observation has shape {obs['observation'].shape}")
        actor(obs["observation"], obs["desired_goal"])  # compile outside the timing
        start_time = time.perf_counter()
        for i in bar:
            obs, _ = env.reset(seed=reference_seed(seed, i))
            info = {}
            for _ in range(length):
                action = actor(obs["observation"], obs["desired_goal"])
                obs, _, _, _, info = env.step(action)
            success[i] = float(info.get("is_success", 0.0))
            distance[i] = float(np.linalg.norm(obs["achieved_goal"] - obs["desired_goal"]))
    finally:
        env.close()
    seconds = time.perf_counter() - start_time
    table = evaluation.outcome_table({"is_success": success}, has_obstacle=False)
    return {
        **table,
        "episodes": int(episodes),
        "mean_final_distance": float(distance.mean()),
        "episodes_per_s": episodes / seconds if seconds > 0 else float("inf"),
        "eval_seconds": seconds,
        "seed": int(seed),
        "env_id": reference.ENV_ID,
        "episode_length": length,
    }


def _check_stored_run(run_dir: Path) -> None:
    """check_reference_compatible on config.json alone (load_policy reports a bad run dir)."""
    try:
        _, spec = trained.read_run_spec(run_dir)
    except RunError:
        return
    check_reference_compatible(spec)


def evaluate_run_reference(
    run_dir,
    episodes: int = DEFAULT_EPISODES,
    *,
    seed: int = 0,
    chunk: int = evaluation.DEFAULT_CHUNK,
    mjx: bool = True,
    progress: Callable | None = None,
    write: bool = True,
    epoch: int | None = None,
) -> dict:
    """The reference's success beside the MJX env's, for a run's last checkpoint (or ``epoch``'s).

    The MJX numbers come from the run's eval.json when it holds the same
    checkpoint, episode count and seed, else from a fresh evaluation, which
    writes eval.json only where the run has none: an eval.json of another
    evaluation (say Table I's 10^5 episodes) is kept. ``mjx=False`` skips them.
    Writes eval_gymnasium.json.
    """
    import datetime
    import json

    evaluation.check_counts(episodes, chunk)
    _check_stored_run(Path(run_dir))  # refuse S2 / 5-D runs before loading anything
    policy = trained.load_policy(run_dir, epoch)
    check_reference_compatible(policy.spec)
    reference_result = evaluate_reference(policy, episodes, seed=seed, progress=progress)
    mjx_record, source = None, None
    if mjx:  # the stored record if it holds this evaluation, else evaluate the loaded policy
        mjx_record = evaluation.stored_run_record(
            policy.run_dir, episodes, seed=seed, epoch=policy.epoch
        )
        source = "eval.json"
        if mjx_record is None:
            kept = (policy.run_dir / "eval.json").exists()  # another evaluation's: left as is
            mjx_record = evaluation.evaluate_loaded_run(
                policy,
                episodes,
                seed=seed,
                chunk=chunk,
                progress=progress,
                write=write and not kept,
            )
            source = "evaluated"
    mjx_part = None
    if mjx_record is not None:
        keys = ("success", "failed_to_reach", "episodes", "mean_final_distance", "seed")
        mjx_part = {k: mjx_record[k] for k in keys} | {"source": source}
    case = evaluation.case_of(policy.spec)
    record = {
        "run_dir": str(policy.run_dir),
        "name": policy.spec.name,
        "scenario": case[0],
        "reward": case[1],
        "checkpoint_epoch": policy.epoch,
        "episodes": int(episodes),
        "seed": int(seed),
        "gymnasium": reference_result,
        "mjx": mjx_part,
        "success_difference_points": (
            reference_result["success"]["percent"] - mjx_part["success"]["percent"]
            if mjx_part
            else None
        ),
        "time": datetime.datetime.now().isoformat(timespec="seconds"),
    }
    if write:
        evaluation._write_text(
            policy.run_dir / "eval_gymnasium.json", json.dumps(record, indent=2) + "\n"
        )
    return record


def markdown_table(record: dict) -> str:
    header = ("run", "env", "epoch", "episodes", "success % [95% CI]", "mean final distance (m)")
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    name = Path(record["run_dir"]).name
    rows = [("Gymnasium FetchPickAndPlace-v4", record["gymnasium"])]
    if record["mjx"]:
        rows.append(("MJX", record["mjx"]))
    for env_name, part in rows:
        cells = [
            name,
            env_name,
            str(record["checkpoint_epoch"]),
            str(part["episodes"]),
            evaluation._cell(part["success"]),
            f"{part['mean_final_distance']:.4f}",
        ]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)
