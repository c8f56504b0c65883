"""Batch evaluation of a trained run: the paper's Table I from many fresh episodes.

:func:`evaluate_run` loads a run's last checkpoint, or a kept ``epoch`` (read-only, through
:func:`ddpg_jax.trained.load_policy`), rebuilds its env from ``config.json`` and
runs the deterministic policy (no exploration noise) on ``episodes`` fresh
random episodes, ``chunk`` at a time. Every chunk calls one compiled function
``chunk_fn(actor_params, normalizer, key, start)``: episode ``i`` resets from
``fold_in(key, i)`` for ``i`` in ``start + arange(chunk)``, so an episode does
not depend on the chunk it falls in; the last chunk is padded with episodes
past the end, which are dropped before counting. Outcomes are counted and the
distances summed on the host in episode order, so the numbers do not depend
on the chunking, up to float rounding: XLA may round a batch of another size
differently in the last bit, which can move a borderline episode.

Table I columns: success, failed to reach and collision (S2 only), which sum
to 100 %; each with a 95 % Wilson score interval. Also the mean final
block-target distance and episodes/s (compile time excluded). For an env that
says where its targets lie (``env.target_band`` and ``env.TARGET_BANDS``: the
Fetch env's on the table, in the air below the success radius, above it), the
success rate within each band too, ``by_target_band`` (:func:`band_split`): a
policy that pushes the block and never lifts it succeeds only in the first two.

Runs of one configuration trained from different seeds (the same
``config_digest``) get a summary row, :func:`seed_summaries`: mean, sample
standard deviation, min and max of each column over the seeds.
"""

from __future__ import annotations

import datetime
import hashlib
import json
import math
import os
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from ddpg_jax import trained
from ddpg_jax.spec import (
    RESUME_CHANGEABLE,
    RunError,
    RunSpec,
    reach_gain,
    reach_term_text,
    spec_after,
)
from ddpg_jax.training import networks_for

Z_95 = 1.959963984540054  # two-sided 95 % normal quantile
EVAL_STREAM = 0xE7A1  # evaluation keys: fold_in(fold_in(PRNGKey(seed), this), episode)
DEFAULT_EPISODES = 100_000
DEFAULT_CHUNK = 8192
COLUMNS = ("success", "failed_to_reach", "collision")
COLUMN_TITLES = {
    "success": "success %",
    "failed_to_reach": "failed to reach %",
    "collision": "collision %",
}
# Table I of the paper (10^5 test episodes): (success, failed to reach, collision) %.
PAPER_TABLE = {
    ("s1", "sparse"): (94.265, 5.735, None),
    ("s1", "dense"): (36.03, 63.97, None),
    ("s2", "sparse"): (71.844, 9.618, 18.538),
    ("s2", "dense"): (16.477, 83.271, 0.252),
}


# ------------------------------------------------------------ statistics


def wilson_interval(successes: int, n: int, z: float = Z_95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion, as fractions in [0, 1]."""
    if n <= 0:
        raise ValueError(f"n must be positive, got {n}")
    if not 0 <= successes <= n:
        raise ValueError(f"successes must be in [0, {n}], got {successes}")
    p = successes / n
    z2 = z * z
    denominator = 1.0 + z2 / n
    center = (p + z2 / (2 * n)) / denominator
    half = z / denominator * math.sqrt(p * (1.0 - p) / n + z2 / (4 * n * n))
    low = 0.0 if successes == 0 else max(0.0, center - half)  # exact at the ends
    high = 1.0 if successes == n else min(1.0, center + half)
    return low, high


def proportion(count: int, n: int) -> dict:
    """{count, percent, ci95: [low, high]} (percent)."""
    low, high = wilson_interval(count, n)
    return {"count": int(count), "percent": 100.0 * count / n, "ci95": [100 * low, 100 * high]}


def outcome_table(outcomes: dict[str, np.ndarray], has_obstacle: bool) -> dict:
    """Table I columns from per-episode 0/1 outcomes (is_success, collided).

    The columns partition the episodes (they sum to 100 %): success; collision
    (S2 only) = collided and not a success; failed to reach = the rest.
    """
    success = np.asarray(outcomes["is_success"]) > 0.5
    n = int(success.size)
    if n == 0:
        raise ValueError("no episodes")
    collided = np.asarray(outcomes.get("collided", np.zeros(n))) > 0.5
    collision = collided & ~success if has_obstacle else np.zeros(n, bool)
    failed = ~success & ~collision
    return {
        "success": proportion(int(success.sum()), n),
        "failed_to_reach": proportion(int(failed.sum()), n),
        "collision": proportion(int(collision.sum()), n) if has_obstacle else None,
    }


def band_split(is_success, band, names: Sequence[str]) -> list[dict]:
    """Success within each target band: [{band, episodes, success}] in band order.

    ``band`` (n,) holds each episode's index into ``names``; ``success`` is a
    :func:`proportion` of that band's episodes, None for a band without any.
    """
    success = np.asarray(is_success) > 0.5
    band = np.asarray(band)
    rows = []
    for index, name in enumerate(names):
        inside = band == index
        n = int(inside.sum())
        rows.append({
            "band": name,
            "episodes": n,
            "success": proportion(int(success[inside].sum()), n) if n else None,
        })  # fmt: skip
    return rows


def band_note(record: dict) -> str | None:
    """A line with the success rate in each target band, None without bands."""
    rows = record.get("by_target_band")
    if not rows:
        return None
    cells = [
        f"{row['band']} {row['success']['percent']:.2f}% of {row['episodes']}"
        if row["success"]
        else f"{row['band']}: none"
        for row in rows
    ]
    return "success by target: " + "; ".join(cells)


# ------------------------------------------------------------ the unroll


def policy_controller(networks, actor_params, normalizer):
    """The deterministic policy (no exploration noise) as a batched ``act(obs)`` for :func:`unroll`."""

    def act(obs):
        return networks.policy(actor_params, normalizer, obs["observation"], obs["desired_goal"])

    return act


def checkpoint_controller(policy: trained.PolicyCheckpoint):
    """A loaded run's deterministic policy as a batched ``act(obs)`` on ``policy.env``."""
    networks = networks_for(policy.env, policy.spec.ddpg)
    return policy_controller(networks, policy.actor_params, policy.normalizer)


def record_episodes(env, act, episodes: int, seed: int, frame):
    """``frame(state)`` over episodes 0..episodes-1 from ``PRNGKey(seed)``, as numpy.

    Each leaf is stacked (T + 1, episodes, ...), the reset state first (:func:`unroll`).
    """
    run = jax.jit(lambda key: unroll(env, act, key, jnp.arange(episodes), record=frame)[1])
    return jax.device_get(run(jax.random.PRNGKey(seed)))


def policy_unroll(env, networks, actor_params, normalizer, key, index, record=None):
    """Episodes ``index`` (E,) of the deterministic policy; see :func:`unroll`."""
    return unroll(env, policy_controller(networks, actor_params, normalizer), key, index, record)


def unroll(env, act, key, index, record=None):
    """Episodes ``index`` (E,) of a batched controller ``act(obs) -> (E, action_size)``.

    Episode i resets from ``fold_in(key, i)``, so it is the same episode
    whatever batch it runs in. Returns the final state and, if ``record`` is
    given, ``record(state)`` at every step stacked as (T + 1, E, ...) (the reset
    state first); else None.
    """
    keys = jax.vmap(lambda i: jax.random.fold_in(key, i))(index)
    state = jax.vmap(env.reset)(keys)

    def step(state, _):
        state = jax.vmap(env.step)(state, act(state.obs))
        return state, None if record is None else record(state)

    final, frames = jax.lax.scan(step, state, None, length=env.episode_length)
    if record is not None:
        frames = jax.tree.map(
            lambda f, rest: jnp.concatenate([f[None], rest]), record(state), frames
        )
    return final, frames


def make_chunk_fn(env, config, chunk: int) -> Callable:
    """Jitted ``(actor_params, normalizer, key, start) -> per-episode outcomes (chunk,)``.

    ``start`` is traced: every chunk runs the same compiled program.
    """
    networks = networks_for(env, config)

    def run_chunk(actor_params, normalizer, key, start):
        index = start + jnp.arange(chunk, dtype=jnp.int32)
        final, _ = policy_unroll(env, networks, actor_params, normalizer, key, index)
        metrics = final.metrics
        distance = metrics.get("distance")
        if distance is None:
            distance = jnp.linalg.norm(
                final.obs["achieved_goal"] - final.obs["desired_goal"], axis=-1
            )
        out = {"is_success": metrics["is_success"], "distance": distance}
        if hasattr(env, "target_band"):
            out["target_band"] = env.target_band(final.obs["desired_goal"])
        for name in ("failed_to_reach", "collided", "physics_unstable"):
            if name in metrics:
                out[name] = metrics[name]
        return out

    return jax.jit(run_chunk)


def _no_bar(iterable, **_):
    return iterable


def evaluate_policy(
    policy: trained.PolicyCheckpoint,
    episodes: int,
    *,
    seed: int = 0,
    chunk: int = DEFAULT_CHUNK,
    progress: Callable | None = None,
) -> dict:
    """Table I of ``policy`` on ``episodes`` episodes; see the module docstring.

    ``progress``: a tqdm-like wrapper of the chunk iterator (None: no bar).
    """
    check_counts(episodes, chunk)
    chunk = chunk_size(episodes, chunk)
    env, spec = policy.env, policy.spec
    key = jax.random.fold_in(jax.random.PRNGKey(seed), EVAL_STREAM)
    fn = make_chunk_fn(env, spec.ddpg, chunk)
    start_time = time.perf_counter()
    compiled = fn.lower(policy.actor_params, policy.normalizer, key, jnp.int32(0)).compile()
    compile_seconds = time.perf_counter() - start_time

    starts = range(0, episodes, chunk)
    bar = (progress or _no_bar)(starts, total=len(starts), desc=spec.name, unit="chunk")
    pieces: list[dict] = []
    start_time = time.perf_counter()
    for start in bar:
        out = compiled(policy.actor_params, policy.normalizer, key, jnp.int32(start))
        pieces.append(jax.device_get(out))
    eval_seconds = time.perf_counter() - start_time
    outcomes = {
        name: np.concatenate([p[name] for p in pieces])[:episodes] for name in pieces[0]
    }  # the padding past `episodes` is dropped here

    # A ghost obstacle collides with nothing: no collision column, not a 0%.
    table = outcome_table(outcomes, spec.obstacle_is_solid)
    if "target_band" in outcomes:
        table["by_target_band"] = band_split(
            outcomes["is_success"], outcomes["target_band"], env.TARGET_BANDS
        )
    distance = outcomes["distance"].astype(np.float64)
    unstable = outcomes.get("physics_unstable", np.zeros(episodes))
    return {
        **table,
        "episodes": int(episodes),
        "mean_final_distance": float(np.mean(distance)),
        "physics_unstable": int((np.asarray(unstable) > 0.5).sum()),
        "episodes_per_s": episodes / eval_seconds if eval_seconds > 0 else float("inf"),
        "eval_seconds": eval_seconds,
        "compile_seconds": compile_seconds,
        "seed": int(seed),
        "chunk": int(chunk),
        "chunks": len(starts),
    }


def chunk_size(episodes: int, chunk: int) -> int:
    """The episodes of each compiled unroll: at most ``chunk``, as few unrolls as that
    allows, and those of equal size, so that the last one's padding is under one
    episode per unroll (10,000 episodes at most 8192 a chunk: 2 of 5000, not 2 of
    8192 with 6384 discarded)."""
    chunks = -(-episodes // chunk)
    return -(-episodes // chunks)


def check_counts(episodes, chunk) -> None:
    for name, value in (("--episodes", episodes), ("--chunk", chunk)):
        if not isinstance(value, int) or isinstance(value, bool) or value < 1:
            raise RunError(f"{name} must be a positive int, got {value!r}")


# ------------------------------------------------------------ runs and tables


def case_of(spec: RunSpec) -> tuple[str, str] | None:
    """(scenario, reward) of a Fetch run (the paper's case), None for other envs."""
    if spec.env != "fetch":
        return None
    return spec.env_config["scenario"], spec.env_config["reward"]


# What a run adds to the paper's S2 task (the reward and spawn terms a resume or a
# curriculum stage may change); the case column names them when set.
SHAPING_FIELDS = RESUME_CHANGEABLE["fetch"]


def shaping_of(spec: RunSpec) -> dict:
    """The S2 run's collision penalty and spawn clearances, and a Fetch run's reach
    term when it has one (``c_reach``); {} for other runs."""
    shaping = {}
    if spec.env == "fetch" and reach_gain(spec.env_config) > 0:
        shaping["c_reach"] = reach_gain(spec.env_config)
    if spec.has_obstacle:
        shaping.update({name: spec.env_config[name] for name in SHAPING_FIELDS})
    return shaping


def comparable_to_paper(spec: RunSpec) -> bool:
    """False for an S2 run whose obstacle is a ghost (--obstacle-ghost): it is neither
    trained nor tested on S2, so no paper row goes beside it."""
    return spec.obstacle_is_solid or not spec.has_obstacle


def paper_row(case: tuple[str, str] | None) -> dict | None:
    if case not in PAPER_TABLE:
        return None
    values = PAPER_TABLE[case]
    return {name: value for name, value in zip(COLUMNS, values, strict=True)}


def config_digest(spec: RunSpec) -> str:
    """A short hash of a run's configuration, its seed (and epoch budget) left out.

    Runs with the same digest differ only in their training seed. The seeds of
    one curriculum share it whichever of its stages they have begun: a seed
    that never reached a gated stage's test success is one of them too.
    """
    if spec.pending_stages:
        spec = spec_after(spec, spec.epochs)[0]
    values = spec.to_dict()
    # given_bounds says how the bounds were set, not what they are.
    for key in ("seed", "epochs", "save_buffer", "stages_begun", "given_bounds"):
        values.pop(key, None)
    if not values["curriculum"]:
        del values["curriculum"]  # as before the field: earlier runs keep their digest
    if values["env_config"].get("obstacle_block_clearance") == 0.0:
        del values["env_config"]["obstacle_block_clearance"]  # the same: 0, as before it
    if values["env_config"].get("obstacle_ghost") is False:
        del values["env_config"]["obstacle_ghost"]  # a solid obstacle, as before the field
    if values["env_config"].get("c_reach") == 0.0:
        del values["env_config"]["c_reach"]  # no reach term, as before the field
    return hashlib.sha256(json.dumps(values, sort_keys=True).encode()).hexdigest()[:12]


def _identity(spec: RunSpec) -> dict:
    """What tells a run's seed apart from its configuration (for :func:`seed_summaries`)."""
    return {"train_seed": spec.seed, "config_digest": config_digest(spec)}


def matching_record(run_dir: str | Path, epoch: int, episodes: int, seed: int) -> dict | None:
    """The run's eval.json if it holds this checkpoint epoch, episode count and seed."""
    try:
        record = json.loads((Path(run_dir) / "eval.json").read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(record, dict):
        return None
    wanted = {"checkpoint_epoch": epoch, "episodes": episodes, "seed": seed}
    if any(record.get(k) != v for k, v in wanted.items()) or "success" not in record:
        return None
    return record


def unstable_note(record: dict) -> str | None:
    """A line for an evaluation in which some episodes had a physics step undone."""
    count = int(record.get("physics_unstable") or 0)
    if count == 0:
        return None
    return (
        f"{count} of {record['episodes']} episodes had a non-finite physics step "
        "(undone); they are counted by their final state, as every episode"
    )


def stored_run_record(
    run_dir: str | Path, episodes: int, *, seed: int = 0, epoch: int | None = None
) -> dict | None:
    """The run's eval.json, marked ``"reused": True``, when it holds this evaluation.

    That is: the checkpoint epoch (``epoch``, else the last kept; an epoch no
    longer kept is refused), the episode count and the seed. Decided from
    config.json and the checkpoint index alone: no env is built, nothing restored.
    """
    run_dir = Path(run_dir)
    _, spec, at = trained.checkpoint_spec(run_dir, epoch)  # refuses an epoch no longer kept
    stored = matching_record(run_dir, at, episodes, seed)
    if stored is None:
        return None
    return {**stored, "run_dir": str(run_dir), **_identity(spec), "reused": True}


def evaluate_run(
    run_dir: str | Path,
    episodes: int = DEFAULT_EPISODES,
    *,
    seed: int = 0,
    chunk: int = DEFAULT_CHUNK,
    progress: Callable | None = None,
    write: bool = True,
    reuse: bool = False,
    epoch: int | None = None,
    announce: Callable[[trained.PolicyCheckpoint], None] | None = None,
) -> dict:
    """Evaluates a run's last checkpoint; writes eval.json and eval.md into the run dir.

    ``reuse``: return the run's eval.json instead (:func:`stored_run_record`)
    when it holds the same checkpoint epoch, episode count and seed.
    ``epoch``: evaluate that kept checkpoint instead of the last (the record
    says which, as ``checkpoint_epoch``). ``announce(policy)``: called once the
    checkpoint has loaded, before the compile (eval.py says what is about to run).
    """
    check_counts(episodes, chunk)
    if reuse:
        stored = stored_run_record(run_dir, episodes, seed=seed, epoch=epoch)
        if stored is not None:
            return stored
    policy = trained.load_policy(run_dir, epoch)
    if announce is not None:
        announce(policy)
    return evaluate_loaded_run(
        policy, episodes, seed=seed, chunk=chunk, progress=progress, write=write
    )


def evaluate_loaded_run(
    policy: trained.PolicyCheckpoint,
    episodes: int = DEFAULT_EPISODES,
    *,
    seed: int = 0,
    chunk: int = DEFAULT_CHUNK,
    progress: Callable | None = None,
    write: bool = True,
) -> dict:
    """evaluate_run for a policy already loaded with :func:`ddpg_jax.trained.load_policy`."""
    result = evaluate_policy(policy, episodes, seed=seed, chunk=chunk, progress=progress)
    case = case_of(policy.spec)
    record = {
        "run_dir": str(policy.run_dir),
        "name": policy.spec.name,
        "env": policy.spec.env,
        "scenario": case[0] if case else None,
        "reward": case[1] if case else None,
        **shaping_of(policy.spec),
        "checkpoint_epoch": policy.epoch,
        "env_steps": policy.meta.get("env_steps"),
        **_identity(policy.spec),
        **result,
        "paper": paper_row(case) if comparable_to_paper(policy.spec) else None,
        "device": jax.devices()[0].device_kind,
        "backend": jax.default_backend(),
        "time": datetime.datetime.now().isoformat(timespec="seconds"),
    }
    if write:
        _write_text(policy.run_dir / "eval.json", json.dumps(record, indent=2) + "\n")
        _write_text(policy.run_dir / "eval.md", markdown_table([record]) + "\n")
    return record


def _write_text(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def _cell(column: dict | None) -> str:
    if column is None:
        return "n/a"
    low, high = column["ci95"]
    return f"{column['percent']:.3f} [{low:.3f}, {high:.3f}]"


def _paper_cell(value: float | None) -> str:
    return "n/a" if value is None else f"{value:.3f}"


HEADER = (
    "run",
    "case",
    "epoch",
    "episodes",
    "success % [95% CI]",
    "failed to reach % [95% CI]",
    "collision % [95% CI]",
    "mean final distance (m)",
    "episodes/s",
)


def markdown_rows(record: dict, compare_paper: bool = False) -> list[list[str]]:
    case = _case_text(record)
    row = [
        Path(record["run_dir"]).name,
        case,
        str(record["checkpoint_epoch"]),
        str(record["episodes"]),
        *(_cell(record[name]) for name in COLUMNS),
        f"{record['mean_final_distance']:.4f}",
        f"{record['episodes_per_s']:.0f}",
    ]
    rows = [row]
    if compare_paper:
        paper = record.get("paper")
        values = [_paper_cell(paper[name]) for name in COLUMNS] if paper else ["-"] * 3
        episodes = "100000" if paper else "-"
        # The paper's own case, without what the run adds to it (C=3, a reach term, ...).
        rows.append(["paper (Table I)", _paper_case(record), "-", episodes, *values, "-", "-"])
    return rows


def seed_summaries(records: Sequence[dict]) -> list[dict]:
    """Mean, sample sd, min and max (percent) of each column over runs that differ only in seed.

    Groups the records of distinct runs by (config_digest, episodes, eval
    seed); a group with two or more training seeds gives one summary: ``{"case", "runs",
    "train_seeds", "epochs", "copies_left_out", "episodes", "n", column: {"mean", "sd",
    "min", "max"} or None}``. Each training seed counts once: of several runs of one seed
    (a copied or resumed run dir), the one at the latest checkpoint epoch, and the others'
    names go to ``copies_left_out``. The digest leaves the epoch budget out, so seeds
    stopped by a time limit at different epochs share a summary; ``epochs`` lists each
    seed's checkpoint epoch, and the table shows them. Records without a digest (older
    eval.json files) are left out.
    """
    groups: dict[tuple, dict[str, dict]] = {}
    for record in records:
        if record.get("config_digest") is None:
            continue
        key = (record["config_digest"], record["episodes"], record["seed"])
        groups.setdefault(key, {})[str(record["run_dir"])] = record
    summaries = []
    for (_, episodes, _), by_run in groups.items():
        by_seed: dict = {}
        copies = []
        for record in by_run.values():
            kept = by_seed.get(record.get("train_seed"))
            if kept is not None and record["checkpoint_epoch"] <= kept["checkpoint_epoch"]:
                copies.append(record)
                continue
            if kept is not None:
                copies.append(kept)
            by_seed[record.get("train_seed")] = record
        members = list(by_seed.values())
        if len(members) < 2:
            continue  # one run, or copies of one seed's run
        first = members[0]
        summary = {
            "case": _case_text(first),
            "runs": [Path(m["run_dir"]).name for m in members],
            "train_seeds": [m.get("train_seed") for m in members],
            "epochs": [m["checkpoint_epoch"] for m in members],
            "copies_left_out": [Path(m["run_dir"]).name for m in copies],
            "episodes": episodes,
            "n": len(members),
        }
        for name in COLUMNS:
            if first[name] is None:
                summary[name] = None
                continue
            values = np.array([m[name]["percent"] for m in members], dtype=np.float64)
            summary[name] = {
                "mean": float(values.mean()),
                "sd": float(values.std(ddof=1)),
                "min": float(values.min()),
                "max": float(values.max()),
            }
        summaries.append(summary)
    return summaries


def _paper_case(record: dict) -> str:
    """The paper's case of the record, "s2 sparse" (the env's name for other envs)."""
    if not record["scenario"]:
        return record["env"]
    return f"{record['scenario']} {record['reward']}"


def _case_text(record: dict) -> str:
    """The case, with the S2 shaping the record holds: "s2 sparse, C=3, clearance 0.03 m"
    (and ", block clearance 0.03 m" or ", ghost obstacle (not S2)" where the record
    has one; "s1 dense, reach term 0.5" for a run with ``c_reach``)."""
    if not record["scenario"]:
        return _paper_case(record)
    parts = [_paper_case(record)]
    if record.get("c_reach"):
        parts.append(reach_term_text(record["c_reach"]))
    if record.get("collision_penalty"):
        parts.append(f"C={record['collision_penalty']:g}")
    if record.get("obstacle_clearance") is not None:
        parts.append(f"clearance {record['obstacle_clearance']:g} m")
    if record.get("obstacle_block_clearance"):
        parts.append(f"block clearance {record['obstacle_block_clearance']:g} m")
    if record.get("obstacle_ghost"):
        parts.append("ghost obstacle (not S2)")
    return ", ".join(parts)


def _summary_cell(column: dict | None) -> str:
    if column is None:
        return "n/a"
    return f"{column['mean']:.3f} ± {column['sd']:.3f} ({column['min']:.3f}-{column['max']:.3f})"


def summary_row(summary: dict) -> list[str]:
    seeds = ", ".join(str(s) for s in summary["train_seeds"])
    label = f"mean ± sd (min-max) of {summary['n']} runs (seeds {seeds})"
    if summary["copies_left_out"]:
        label += f"; same-seed copies left out: {', '.join(summary['copies_left_out'])}"
    epochs = sorted(set(summary["epochs"]))
    return [
        label,
        summary["case"],
        str(epochs[0]) if len(epochs) == 1 else ", ".join(str(e) for e in summary["epochs"]),
        f"{summary['episodes']} each",
        *(_summary_cell(summary[name]) for name in COLUMNS),
        "-",
        "-",
    ]


def markdown_table(records: Sequence[dict], compare_paper: bool = False) -> str:
    """Table I rows of ``records``, then one summary row per group of seeds."""
    lines = ["| " + " | ".join(HEADER) + " |", "|" + "---|" * len(HEADER)]
    for record in records:
        for row in markdown_rows(record, compare_paper):
            lines.append("| " + " | ".join(row) + " |")
    for summary in seed_summaries(records):
        lines.append("| " + " | ".join(summary_row(summary)) + " |")
    return "\n".join(lines)
