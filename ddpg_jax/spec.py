"""What a run computes: the :class:`RunSpec`, and the rules that build, resume and stage one.

* :func:`build_spec` turns options by field name (EnvConfig, DDPGConfig and
  RUN_FIELDS) into a spec: the preset's values with the options on top, each
  checked, a bad one named by its command-line flag.
* :func:`resumed_spec` is a resume's spec: the stored one with the options on
  top, where only RESUME_CHANGEABLE fields (and the epochs and save_buffer)
  may change, the critic's reward bounds following the env's; :func:`spec_after` moves the ``--curriculum`` stages that begin by an epoch
  into the env config by the same rule.
* :func:`spec_from_config` reads a spec back from config.json's dict and checks
  it as a new run's; :func:`make_env` builds the env it describes.

Nothing here reads or writes a run directory. Failures a user can fix raise
:class:`RunError` with a one-line message, as the rest of the package does
(run, trained, evaluation, plots, video, reference_eval); train.py and eval.py
catch it and exit with its ``exit_code``.
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ddpg_jax.config import DDPGConfig, paper_epochs, preset
from ddpg_jax.point_env import PointReach

ENV_NAMES = ("fetch", "point")
PRESET_NAMES = ("default", "paper")
DEFAULT_EPOCHS = 100  # the default preset; the paper preset: its 5·10^6 env steps
# EnvConfig values a preset sets for S2 unless given: the default preset charges
# each step of obstacle contact (not in the paper; benchmarks/NOTES.md, v8: at
# equal env steps it cut collisions from 32% to 9%); the paper preset keeps eq. 1/2.
PRESET_S2_ENV = {"default": {"collision_penalty": 1.0}, "paper": {}}
POINT_ENV_FIELDS = ("episode_length", "action_cost")  # what the CLI may set on PointReach
POINT_ENV_DEFAULTS = {"episode_length": 16, "action_cost": 0.0}


class RunError(Exception):
    """A problem the user can fix; the message is one line. ``exit_code`` for the CLI."""

    exit_code = 2


class ResumeMismatch(RunError):
    """A resume's options differ from the stored run in what a resume may not change."""


@dataclasses.dataclass(frozen=True)
class RunSpec:
    """Everything that determines what a run computes (and must match on resume)."""

    env: str  # "fetch" (MJX Fetch pick-and-place) or "point" (PointReach, for tests)
    env_config: dict  # every EnvConfig field (fetch) or PointReach keyword (point)
    ddpg: DDPGConfig
    preset: str
    seed: int
    epochs: int  # total epochs of the run (a resume may raise it)
    save_buffer: bool  # checkpoints hold the replay buffer
    # The schedule given: ((epoch, {field: value}), ...), each a set of
    # RESUME_CHANGEABLE[env] values the run trains with after that epoch
    # (ascending). A stage (epoch, values, min_test_success) is gated: it
    # begins after the first epoch >= epoch whose test success reaches
    # min_test_success (:func:`stage_due`). env_config holds the values in
    # force: the first stages_begun stages have moved into it, the rest are
    # to come.
    curriculum: tuple = ()
    stages_begun: int = 0
    # The reward bounds (of BOUNDS) given as options, to the new run or a
    # resume: they stay as given. The others are the env's own and follow its
    # reward range when a resume or a stage changes it. None: not recorded (a
    # run stored before this field): spec_from_config reads them from the
    # run's recorded options; without those a bound equal to the env's is
    # taken as the env's own (:func:`given_bounds`).
    given_bounds: tuple | None = None

    @property
    def pending_stages(self) -> tuple:
        return self.curriculum[self.stages_begun :]

    @property
    def episode_length(self) -> int:
        return int(self.env_config["episode_length"])

    @property
    def has_obstacle(self) -> bool:
        return self.env == "fetch" and self.env_config["scenario"] == "s2"

    @property
    def obstacle_is_solid(self) -> bool:
        """S2 with an obstacle that collides (not --obstacle-ghost): collisions are measured."""
        return self.has_obstacle and not self.env_config.get("obstacle_ghost", False)

    @property
    def name(self) -> str:
        if self.env == "fetch":
            return f"{self.env_config['scenario']}-{self.env_config['reward']}"
        return self.env

    def to_dict(self) -> dict:
        values = dataclasses.asdict(self)
        return json.loads(json.dumps(values))  # tuples -> lists, as config.json holds it

    @classmethod
    def from_dict(cls, values: Mapping) -> RunSpec:
        env_config = {
            k: tuple(v) if isinstance(v, list) else v for k, v in values["env_config"].items()
        }
        if values["env"] == "fetch":
            # A field the run's config.json lacks did not exist when it was
            # trained: rebuild the env without it, not with today's default.
            env_config = {**_import_mjx_fetch().config.FIELDS_ADDED_LATER, **env_config}
        else:
            env_config = {**POINT_ENV_DEFAULTS, **env_config}
        ddpg = {k: tuple(v) if isinstance(v, list) else v for k, v in values["ddpg"].items()}
        return cls(
            env=values["env"],
            env_config=env_config,
            ddpg=DDPGConfig(**ddpg),
            preset=values["preset"],
            seed=int(values["seed"]),
            epochs=int(values["epochs"]),
            save_buffer=bool(values["save_buffer"]),
            curriculum=tuple(_stage(*stage) for stage in values.get("curriculum", ())),
            stages_begun=int(values.get("stages_begun", 0)),
            given_bounds=_read_given_bounds(values.get("given_bounds")),
        )


def _read_given_bounds(value) -> tuple | None:
    if value is None:
        return None
    if not isinstance(value, (list, tuple)) or not set(value) <= set(BOUNDS):
        raise ValueError(f"given_bounds must be a list of {BOUNDS}, got {value!r}")
    return tuple(b for b in BOUNDS if b in value)


def _import_mjx_fetch():
    """mjx_fetch, imported on first use (its import silences mujoco.mjx's prints)."""
    import mjx_fetch
    import mjx_fetch.rewards

    return mjx_fetch


def env_field_names() -> tuple[str, ...]:
    mjx_fetch = _import_mjx_fetch()
    return tuple(f.name for f in dataclasses.fields(mjx_fetch.EnvConfig))


DDPG_FIELDS = tuple(f.name for f in dataclasses.fields(DDPGConfig))
RUN_FIELDS = ("env", "preset", "seed", "epochs", "save_buffer", "curriculum")
BOUNDS = ("reward_min", "reward_max")  # the DDPGConfig fields reward_bounds derives


def option_flag(name: str) -> str:
    return "--" + name.replace("_", "-")


def option_error(error: ValueError, names) -> RunError:
    """ValueError of a config -> RunError naming the flag of the field it names."""
    text = str(error)
    found = [
        (m.start(), -len(name), name) for name in names if (m := re.search(rf"\b{name}\b", text))
    ]
    if found:
        return RunError(f"{option_flag(min(found)[2])}: {text}")
    return RunError(text)


def reach_gain(env_config: Mapping[str, Any]) -> float:
    """A run's reach-term gain ``c_reach`` from its env config (0.0 when off, and for
    configs from before the field or of envs without it)."""
    return env_config.get("c_reach", 0.0)


def reach_term_text(c_reach: float) -> str:
    """How tables and plots name a run's reach term (not in the paper): 'reach term 0.5'."""
    return f"reach term {c_reach:g}"


def reward_bounds(env: str, env_config) -> dict:
    """DDPGConfig reward_min/reward_max from the env's one-step reward range
    (``env_config``: an EnvConfig or its dict; PointReach's keywords)."""
    if env == "point":  # -1 when not at the goal, minus action_cost·|a|^2 with |a_i| <= 1
        cost = env_config.get("action_cost", 0.0) * env_config.get("dim", 2)
        return {"reward_min": -1.0 - cost, "reward_max": 0.0}
    if isinstance(env_config, Mapping):
        env_config = _import_mjx_fetch().EnvConfig(**env_config)
    low, high = _import_mjx_fetch().rewards.reward_range(env_config)
    return {
        "reward_min": low if math.isfinite(low) else None,
        "reward_max": high if math.isfinite(high) else None,
    }


def given_bounds(spec: RunSpec) -> tuple:
    """The reward bounds that ``spec`` keeps as given (see RunSpec.given_bounds)."""
    if spec.given_bounds is not None:
        return spec.given_bounds
    own = reward_bounds(spec.env, spec.env_config)
    return tuple(b for b in BOUNDS if getattr(spec.ddpg, b) != own[b])


def build_spec(options: Mapping[str, Any], base: RunSpec | None = None) -> RunSpec:
    """RunSpec from options by field name (EnvConfig, DDPGConfig and RUN_FIELDS).

    Without ``base``: the preset's values (DDPG, and PRESET_S2_ENV's for an
    S2 fetch env) with the options on top, reward bounds from the env unless
    given. With ``base`` (a stored run): its values
    with the options on top.
    """
    env_name = options.get("env", base.env if base else "fetch")
    if env_name not in ENV_NAMES:
        raise RunError(f"--env: unknown env {env_name!r}, expected one of {ENV_NAMES}")
    preset_name = options.get("preset", base.preset if base else "default")
    if preset_name not in PRESET_NAMES:
        raise RunError(f"--preset: unknown preset {preset_name!r}, expected one of {PRESET_NAMES}")

    env_fields = env_field_names() if env_name == "fetch" else POINT_ENV_FIELDS
    all_env_fields = set(env_field_names()) | set(POINT_ENV_FIELDS)
    env_options = {k: v for k, v in options.items() if k in all_env_fields}
    for name in env_options:
        if name not in env_fields:
            other = "fetch" if env_name == "point" else "point"
            raise RunError(f"{option_flag(name)} applies to --env {other} only")
    same_env = base is not None and base.env == env_name
    env_values = {**(base.env_config if same_env else {}), **env_options}
    if base is None and env_name == "fetch" and env_values.get("scenario") == "s2":
        env_values = {**PRESET_S2_ENV[preset_name], **env_values}
    if env_name == "fetch":
        EnvConfig = _import_mjx_fetch().EnvConfig
        try:
            env_config = EnvConfig(**env_values)
        except (ValueError, TypeError) as e:
            raise option_error(e, env_fields) from None
        if unused := env_config.unused_fields(env_options):
            name, why = next(iter(unused.items()))
            raise RunError(f"{option_flag(name)} changes nothing here: {why}")
        env_dict = dataclasses.asdict(env_config)
    else:
        env_dict = {**POINT_ENV_DEFAULTS, **env_values}
        length = env_dict["episode_length"]
        if not isinstance(length, int) or isinstance(length, bool) or length < 1:
            raise RunError(f"--episode-length must be a positive int, got {length!r}")
        cost = env_dict["action_cost"]
        if not isinstance(cost, (int, float)) or not 0 <= cost < math.inf:
            raise RunError(f"--action-cost must be finite and >= 0, got {cost!r}")
        env_config = env_dict

    ddpg_options = {k: v for k, v in options.items() if k in DDPG_FIELDS}
    try:
        if base is not None:
            ddpg = dataclasses.replace(base.ddpg, **ddpg_options)
        else:
            ddpg = preset(preset_name, **{**reward_bounds(env_name, env_config), **ddpg_options})
        ddpg.discount(env_dict["episode_length"])
        ddpg.capacity_episodes(env_dict["episode_length"])
    except ValueError as e:
        raise option_error(e, DDPG_FIELDS) from None

    if "epochs" in options:
        epochs = options["epochs"]
    elif base is not None:
        epochs = base.epochs
    else:
        epochs = paper_epochs(ddpg) if preset_name == "paper" else DEFAULT_EPOCHS
    if not isinstance(epochs, int) or epochs < 1:
        raise RunError(f"--epochs must be a positive int, got {epochs!r}")
    seed = options.get("seed", base.seed if base else 0)
    if not isinstance(seed, int) or not 0 <= seed < 2**32:
        raise RunError(f"--seed must be an int in [0, 2^32), got {seed!r}")
    save_buffer = bool(options.get("save_buffer", base.save_buffer if base else False))
    if "curriculum" in options:
        curriculum = check_curriculum(options["curriculum"], env_name, epochs)
    else:
        curriculum = base.curriculum if base is not None else ()
    stages_begun = base.stages_begun if base is not None and curriculum == base.curriculum else 0
    given = set(given_bounds(base)) if base is not None else set()
    given.update(b for b in BOUNDS if b in options)
    return RunSpec(
        env=env_name,
        env_config=env_dict,
        ddpg=ddpg,
        preset=preset_name,
        seed=seed,
        epochs=epochs,
        save_buffer=save_buffer,
        curriculum=curriculum,
        stages_begun=stages_begun,
        given_bounds=tuple(b for b in BOUNDS if b in given),
    )


def _stage(epoch, values, min_test_success=None) -> tuple:
    """A curriculum stage as RunSpec keeps it: (epoch, values), or gated
    (epoch, values, min_test_success)."""
    gate = () if min_test_success is None else (float(min_test_success),)
    return (int(epoch), dict(values), *gate)


def stage_gate(stage: tuple) -> float | None:
    """The test success a gated stage waits for (None: the stage is not gated)."""
    return stage[2] if len(stage) > 2 else None


def stage_when(stage: tuple) -> str:
    """'after epoch 25', or 'after epoch 25 once test success >= 0.8' (gated)."""
    gate = stage_gate(stage)
    return f"after epoch {stage[0]}" + ("" if gate is None else f" once test success >= {gate:g}")


def stage_due(stage: tuple, epoch: int, test_success: float | None, *, gated: bool = True) -> bool:
    """Whether ``stage`` begins after ``epoch``, whose test success was ``test_success``
    (None: not known): its epoch is reached and, for a gated stage (unless not
    ``gated``: every stage by its epoch), that test success reaches its gate."""
    gate = stage_gate(stage)
    if stage[0] > epoch:
        return False
    if gate is None or not gated:
        return True
    # In float32, as the evaluation's mean is: 9 of 10 episodes (0.89999998) meet 0.9.
    return test_success is not None and np.float32(test_success) >= np.float32(gate)


def check_curriculum(stages, env_name: str, epochs: int) -> tuple:
    """((epoch, {field: value}[, min_test_success]), ...) sorted, or a RunError naming
    what is wrong."""
    out = []
    for stage in stages:
        epoch, values, *gate = stage
        if not isinstance(epoch, int) or isinstance(epoch, bool) or not 1 <= epoch < epochs:
            raise RunError(
                f"--curriculum: a stage begins after an epoch in [1, {epochs}) (the run's "
                f"--epochs is {epochs}), got {epoch!r}"
            )
        if not values:
            raise RunError(f"--curriculum: the stage after epoch {epoch} changes nothing")
        for name in values:
            if name not in RESUME_CHANGEABLE[env_name]:
                raise RunError(
                    f"--curriculum: a stage of --env {env_name} may set "
                    f"{_changeable_flags(env_name)}, got {option_flag(name)}"
                )
        if len(gate) > 1:
            raise RunError(
                f"--curriculum: a stage is (epoch, values[, test success]), got {stage!r}"
            )
        if gate and not (
            isinstance(gate[0], int | float) and not isinstance(gate[0], bool) and 0 < gate[0] <= 1
        ):
            raise RunError(
                f"--curriculum: the stage after epoch {epoch} waits for a test success in "
                f"(0, 1], got {gate[0]!r}"
            )
        out.append(_stage(epoch, values, *gate))
    out.sort(key=lambda stage: stage[0])
    if len({stage[0] for stage in out}) < len(out):
        raise RunError("--curriculum: two stages begin after the same epoch; merge them")
    return tuple(out)


def spec_differences(
    stored: RunSpec, requested: RunSpec, ignore=("epochs", "save_buffer")
) -> list[str]:
    """'name: stored vs requested' for each field that differs (nested dicts flattened),
    except the fields named in ``ignore``."""

    def flat(spec: RunSpec) -> dict:
        out = {}
        for key, value in spec.to_dict().items():
            if isinstance(value, dict):
                out.update(value)  # field names of env and DDPG configs do not collide
            else:
                out[key] = value
        return {k: v for k, v in out.items() if k not in ignore}

    a, b = flat(stored), flat(requested)
    return [f"{k} {a.get(k)!r} (stored) vs {b.get(k)!r} (requested)" for k in a if a[k] != b.get(k)]


# Env fields a resumed run (or a --curriculum stage) may change, per env: e.g.
# the collision penalty raised once the policy lifts the block. They shape the
# reward, the spawn or (obstacle_ghost) whether the obstacle collides, not the
# observation, the action or what the buffer stores: HER recomputes every
# sampled reward from the transition's reward_info, so the checkpoint and the
# buffer stay valid. (A ghost's transitions, where the obstacle may pass
# through the arm, stay in the buffer after it turns solid until newer
# episodes overwrite them.) PointReach's action cost is the same kind of
# term: tests drive a curriculum with it.
RESUME_CHANGEABLE = {
    "fetch": (
        "collision_penalty",
        "obstacle_clearance",
        "obstacle_block_clearance",
        "obstacle_ghost",
    ),
    "point": ("action_cost",),
}


def _changeable_flags(env: str) -> str:
    return ", ".join(option_flag(name) for name in RESUME_CHANGEABLE[env])


def resumed_spec(stored: RunSpec, options: Mapping[str, Any]) -> tuple[RunSpec, dict]:
    """(spec, changes) of a resume: the stored spec with ``options`` on top.

    ``changes`` maps each RESUME_CHANGEABLE[env] field that the options change to
    (stored, new). The critic's reward bounds follow the env's new reward range,
    each one that is the env's own (not given as an option then or now: see
    RunSpec.given_bounds). Any other difference is a RunError.
    """
    requested = build_spec(options, base=stored)
    changes = {
        name: (stored.env_config.get(name), requested.env_config.get(name))
        for name in RESUME_CHANGEABLE[stored.env]
        if stored.env_config.get(name) != requested.env_config.get(name)
    }
    if changes and requested.env == stored.env:
        own = reward_bounds(stored.env, requested.env_config)
        follow = {b: own[b] for b in BOUNDS if b not in requested.given_bounds}
        try:
            ddpg = dataclasses.replace(requested.ddpg, **follow)
        except ValueError as e:  # a given bound on the wrong side of the env's new one
            moved = ", ".join(f"{b} to {v!r}" for b, v in follow.items())
            given = ", ".join(
                f"{option_flag(b)} {getattr(requested.ddpg, b)!r}" for b in requested.given_bounds
            )
            raise RunError(
                f"the env's reward range moves {moved}, past the given {given} ({e}); "
                "train with these settings in a new --run-dir"
            ) from None
        requested = dataclasses.replace(requested, ddpg=ddpg)
        changes.update(
            {
                b: (getattr(stored.ddpg, b), v)
                for b, v in follow.items()
                if getattr(stored.ddpg, b) != v
            }
        )
    ignore = ("epochs", "save_buffer", "given_bounds", *changes)
    differences = spec_differences(stored, requested, ignore=ignore)
    if differences:
        raise ResumeMismatch(
            f"{'; '.join(differences)}: a resume may change only {_changeable_flags(stored.env)} "
            "(and the epochs); resume without the other options or start a new --run-dir"
        )
    return requested, changes


def merge_changes(first: dict, then: dict) -> dict:
    """The changes of two steps in a row: name -> (oldest, newest), none where they meet."""
    merged = dict(first)
    for name, (old, new) in then.items():
        merged[name] = (merged[name][0] if name in merged else old, new)
    return {name: (old, new) for name, (old, new) in merged.items() if old != new}


def spec_after(
    spec: RunSpec,
    epoch: int,
    *,
    new_run: bool = False,
    gated: bool = False,
    test_success: float | None = None,
) -> tuple[RunSpec, dict]:
    """(spec, changes): the spec with the curriculum stages that begin by ``epoch``
    moved into its env config (the reward bounds follow, as on a resume).

    gated: a gated stage begins only if ``test_success``, epoch ``epoch``'s, reaches
    its gate (without ``gated`` every stage by ``epoch`` begins: to check them, or
    to build the next one ahead). new_run: a stage must change something (on a
    resume one may not, once a resume has set what it sets)."""
    changes = {}
    while spec.pending_stages and stage_due(
        spec.pending_stages[0], epoch, test_success, gated=gated
    ):
        begins, values = spec.pending_stages[0][:2]
        try:
            spec, step = resumed_spec(spec, values)
        except RunError as e:
            raise RunError(f"--curriculum: the stage after epoch {begins}: {e}") from None
        if new_run and not step:
            settings = ", ".join(
                f"{option_flag(k)} {str(v).lower() if isinstance(v, bool) else format(v, 'g')}"
                for k, v in values.items()
            )
            raise RunError(
                f"--curriculum: the stage after epoch {begins} changes nothing: the run "
                f"already has {settings} then"
            )
        spec = dataclasses.replace(spec, stages_begun=spec.stages_begun + 1)
        changes = merge_changes(changes, step)
    return spec, changes


def describe_changes(changes: dict) -> str:
    return ", ".join(f"{name} {old!r} -> {new!r}" for name, (old, new) in changes.items())


def spec_from_config(stored, path: Path) -> RunSpec:
    """The RunSpec of config.json's dict ``stored`` (read from ``path``), each value
    checked as a new run's; RunError (one line) naming the file otherwise."""
    try:
        spec = RunSpec.from_dict(stored["spec"])
    except (KeyError, TypeError, ValueError, AttributeError) as e:
        raise RunError(f"{path} does not describe a run: {type(e).__name__}: {e}") from None
    if spec.given_bounds is None and isinstance(stored.get("args"), Mapping):
        # Stored before the field: the options the run was created with say
        # which bounds were given (train.py records only the given ones).
        given = tuple(b for b in BOUNDS if b in stored["args"])
        spec = dataclasses.replace(spec, given_bounds=given)
    try:
        build_spec({}, base=spec)
    except RunError as e:
        raise RunError(f"{path} holds an invalid value: {e}") from None
    return spec


def make_env(spec: RunSpec):
    """The env ``spec`` describes: MJX Fetch pick-and-place, or PointReach."""
    if spec.env == "point":
        return PointReach(**spec.env_config)
    mjx_fetch = _import_mjx_fetch()
    return mjx_fetch.FetchPickAndPlace(mjx_fetch.EnvConfig(**spec.env_config))
