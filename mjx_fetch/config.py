"""Environment configuration: one frozen dataclass, validated on construction."""

from __future__ import annotations

import dataclasses
import math

SCENARIOS = ("s1", "s2")
REWARDS = ("sparse", "dense")
DENSE_OBSTACLE_TERMS = ("proximity", "literal")
ACTION_MODES = ("gripper", "fingers")
# Fields that only the obstacle (S2) or only eq. 2 (dense) reads: set for the
# other case they would change nothing (EnvConfig.unused_fields).
OBSTACLE_ONLY_FIELDS = (
    "obstacle_threshold",
    "c2",
    "dense_obstacle_term",
    "collision_penalty",
    "obstacle_x_range",
    "obstacle_y_half_span",
    "obstacle_z_range",
    "obstacle_speed_range",
    "obstacle_clearance",
    "obstacle_block_clearance",
    "obstacle_radius",
    "obstacle_ghost",
)
DENSE_ONLY_FIELDS = ("c1", "c2", "dense_obstacle_term")
# The scene file's sizes that the spawn check needs before a model is built
# (FetchPickAndPlace checks that its model has them).
XML_OBSTACLE_RADIUS = 0.03
XML_BLOCK_HALF_SIZE = 0.025
XML_TIMESTEP = 0.005  # and the substeps it makes, for cost estimates (n_substeps)


@dataclasses.dataclass(frozen=True)
class EnvConfig:
    """Everything that defines a FetchPickAndPlace task.

    Distances are metres, times seconds. Defaults follow Gymnasium-Robotics'
    FetchPickAndPlace-v4 and the paper (T = 100, thresholds, ranges).
    """

    scenario: str = "s1"  # "s1": no obstacle; "s2": moving obstacle
    reward: str = "sparse"  # eq. 1 ("sparse") or eq. 2 ("dense")
    # Dense obstacle term. "proximity" (default): -c2 * max(0, delta_o - R_o),
    # a penalty that grows as the end-effector nears the obstacle. "literal":
    # -c2 * R_o as eq. 2 is printed, which rewards approaching the obstacle.
    dense_obstacle_term: str = "proximity"
    # "gripper": 4-D action (dx, dy, dz, one command for both fingers), as
    # Gymnasium. "fingers": 5-D (dx, dy, dz, right finger, left finger), as the
    # paper's appendix.
    action_mode: str = "gripper"
    episode_length: int = 100

    distance_threshold: float = 0.05  # delta_d: success radius around the target
    obstacle_threshold: float = 0.05  # delta_o: R_o below this is penalised (eq. 1)
    c1: float = 1.0  # dense gain on R_d
    c2: float = 1.0  # dense gain on the obstacle term
    c3: float = 0.0  # gain on ||qdot||^2 of the 7 arm joints (eq. 3); 0 = off
    # Not in the paper: -c_reach * ||grip site - block|| (m) each step, in either
    # reward; a reason to go to the block, which eq. 2 rewards only once the
    # block moves (benchmarks/RESULTS.md, "Where the paper preset's dense
    # policies go"). Goal-independent, so HER's relabelling stays exact. 0 = off.
    c_reach: float = 0.0
    # Not in the paper: -collision_penalty for each control step in which the
    # obstacle touches the robot (S2). Eq. 1's proximity term is measured
    # from the grip site, and the palm and fingers reach past its 5 cm zone.
    collision_penalty: float = 0.0

    obj_range: float = 0.15  # block (x, y) uniform in +-obj_range around the gripper
    target_range: float = 0.15
    target_in_the_air: bool = True
    target_air_probability: float = 0.5
    target_height_max: float = 0.45
    block_min_gripper_distance: float = 0.1  # block resampled until this far (x, y)

    # Obstacle (S2): a sphere whose x is uniform per episode, whose y sweeps
    # at constant speed and reverses at the y bounds. Offsets are relative to
    # the initial gripper position; heights are absolute.
    obstacle_x_range: float = 0.15
    obstacle_y_half_span: float = 0.25
    obstacle_z_range: tuple[float, float] = (0.42, 0.55)
    obstacle_speed_range: tuple[float, float] = (0.10, 0.30)  # m/s
    # At reset the obstacle's surface is at least this far from the grip site
    # (its position redrawn until so). 0: anywhere in its ranges, where 2.25%
    # of episodes collide in the first control step whatever the policy does
    # (benchmarks/spawn_contacts.py: the obstacle starts touching the
    # gripper); 0.03 m leaves none, and the expert's collision rate moves
    # from 38.4% to 36.6% (expert_rates.py, 1024 episodes).
    obstacle_clearance: float = 0.03
    # And at least this far from the block's box. 0: the obstacle may start
    # overlapping the block (2.84% of resets with the clearance above alone;
    # 1.03% of episodes have the block pushed over 1 cm in three zero-action
    # steps, spawn_contacts.py): a "failed to reach" no policy can avoid.
    # 0.015 m is more than the obstacle travels in a control step (0.3 m/s x
    # 0.04 s) and leaves no such push; the expert's collision rate moves from
    # 36.9% to 35.1% (0.03 m: 33.6%; expert_rates.py, 1024 episodes).
    obstacle_block_clearance: float = 0.015
    obstacle_radius: float | None = None  # sphere radius; None keeps the XML's (0.03)
    # Not in the paper: True makes S2's obstacle a ghost. It moves and is
    # observed as in S2 (the same 34-D observation), but it touches nothing
    # (no contacts, so no collisions) and costs nothing (no eq. 1/2 obstacle
    # term, no collision penalty): S1's task on S2's observation, for a
    # curriculum whose stage then makes it solid (--curriculum
    # N@0.9:obstacle-ghost=false,...), as S1 learns the lift far sooner.
    obstacle_ghost: bool = False

    # Physics. control_dt / timestep substeps per action. The defaults are the
    # "contacts12" variant below: the scene's own 8 substeps of 0.005 s with at
    # most 12 contacts per condim group, 1.34x the scene as written in S2 on an
    # H100. The faster 0.008 s x 5 ("dt0.008x5,contacts12", 2.1x) keeps parity
    # but training learns the lift epochs later on it (benchmarks/RESULTS.md,
    # "Which physics learns the lift"), so it is an option, not the default.
    # None keeps the XML's setting (timestep, iterations) or every contact.
    control_dt: float = 0.04
    timestep: float | None = None
    solver_iterations: int | None = None
    solver_ls_iterations: int | None = None
    # MJX keeps at most this many contacts per condim group (the deepest),
    # so the solver sees fewer rows.
    max_contact_points: int | None = 12

    def __post_init__(self):
        _choice("scenario", self.scenario, SCENARIOS)
        _choice("reward", self.reward, REWARDS)
        _choice("dense_obstacle_term", self.dense_obstacle_term, DENSE_OBSTACLE_TERMS)
        _choice("action_mode", self.action_mode, ACTION_MODES)
        if not isinstance(self.episode_length, int) or self.episode_length < 1:
            raise ValueError(f"episode_length must be a positive int, got {self.episode_length!r}")
        for name in (
            "distance_threshold",
            "obstacle_threshold",
            "obj_range",
            "target_range",
            "target_height_max",
            "obstacle_x_range",
            "obstacle_y_half_span",
            "control_dt",
        ):
            _positive(name, getattr(self, name))
        for name in (
            "c1",
            "c2",
            "c3",
            "c_reach",
            "collision_penalty",
            "block_min_gripper_distance",
            "obstacle_clearance",
            "obstacle_block_clearance",
        ):
            value = getattr(self, name)
            if not _finite(value) or value < 0:
                raise ValueError(f"{name} must be finite and >= 0, got {value!r}")
        if not 0.0 <= self.target_air_probability <= 1.0:
            raise ValueError(
                f"target_air_probability must be in [0, 1], got {self.target_air_probability!r}"
            )
        if self.block_min_gripper_distance >= self.obj_range * math.sqrt(2):
            raise ValueError(
                "block_min_gripper_distance must be below obj_range*sqrt(2), "
                f"got {self.block_min_gripper_distance!r}"
            )
        _interval("obstacle_z_range", self.obstacle_z_range)
        _interval("obstacle_speed_range", self.obstacle_speed_range)
        if self.timestep is not None:
            _positive("timestep", self.timestep)
            ratio = self.control_dt / self.timestep
            if abs(ratio - round(ratio)) > 1e-6:
                raise ValueError(
                    f"timestep must divide control_dt={self.control_dt}, got {self.timestep!r}"
                )
        if self.obstacle_radius is not None:
            _positive("obstacle_radius", self.obstacle_radius)
        if not isinstance(self.obstacle_ghost, bool):
            raise ValueError(f"obstacle_ghost must be a bool, got {self.obstacle_ghost!r}")
        if self.has_obstacle:
            self._check_spawn_bands()
        for name in ("solver_iterations", "solver_ls_iterations", "max_contact_points"):
            value = getattr(self, name)
            if value is not None and (not isinstance(value, int) or value < 1):
                raise ValueError(f"{name} must be a positive int or None, got {value!r}")

    @property
    def n_substeps(self) -> int:
        """Physics steps per control step (control_dt / timestep, or the XML's)."""
        timestep = XML_TIMESTEP if self.timestep is None else self.timestep
        return int(round(self.control_dt / timestep))

    @property
    def resolved_obstacle_radius(self) -> float:
        """The obstacle sphere's radius (obstacle_radius, or the XML's)."""
        return XML_OBSTACLE_RADIUS if self.obstacle_radius is None else self.obstacle_radius

    def _check_spawn_bands(self):
        # The y bands the clearances rule out around the grip site (and the
        # block's box, when set) must leave some y of the sweep free, or the
        # obstacle's start could never be drawn.
        radius = self.resolved_obstacle_radius
        band = self.obstacle_clearance + radius
        terms = f"obstacle_clearance={self.obstacle_clearance} plus the obstacle radius {radius:g}"
        if self.obstacle_block_clearance > 0:
            band += self.obstacle_block_clearance + radius + XML_BLOCK_HALF_SIZE
            terms += (
                f", obstacle_block_clearance={self.obstacle_block_clearance}, the radius "
                f"again and the block's half size {XML_BLOCK_HALF_SIZE:g}"
            )
        if band >= self.obstacle_y_half_span:
            raise ValueError(
                f"{terms} must be below obstacle_y_half_span={self.obstacle_y_half_span}"
            )

    @property
    def action_size(self) -> int:
        return 4 if self.action_mode == "gripper" else 5

    @property
    def has_obstacle(self) -> bool:
        """S2: the obstacle moves through the workspace and is observed."""
        return self.scenario == "s2"

    @property
    def obstacle_is_solid(self) -> bool:
        """S2 and not a ghost: the obstacle collides and the reward's obstacle terms apply."""
        return self.has_obstacle and not self.obstacle_ghost

    def unused_fields(self, names) -> dict[str, str]:
        """Of ``names``, those this task never reads and that are set off their
        default -> why (its scenario or reward)."""
        defaults = {f.name: f.default for f in dataclasses.fields(self)}

        def off_default(name):  # a range given as a list is the tuple it stands for
            value = getattr(self, name)
            return (tuple(value) if isinstance(value, list) else value) != defaults[name]

        unused = {}
        for name in filter(off_default, names):
            if name in OBSTACLE_ONLY_FIELDS and not self.has_obstacle:
                unused[name] = f"scenario {self.scenario} has no obstacle"
            elif name in DENSE_ONLY_FIELDS and self.reward != "dense":
                unused[name] = f"reward {self.reward} does not read it (eq. 2 does)"
        return unused

    def replace(self, **changes) -> EnvConfig:
        return dataclasses.replace(self, **changes)


def _choice(name, value, allowed):
    if value not in allowed:
        raise ValueError(f"{name} must be one of {allowed}, got {value!r}")


def _finite(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _positive(name, value):
    if not _finite(value) or value <= 0:
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")


def _interval(name, value):
    ok = (
        isinstance(value, tuple)
        and len(value) == 2
        and all(_finite(v) for v in value)
        and value[0] <= value[1]
    )
    if not ok:
        raise ValueError(f"{name} must be a (low, high) tuple with low <= high, got {value!r}")


# The physics of the scene file as written: the XML's timestep (0.005 x 8
# substeps) and solver iterations (Newton 4 / 8 line-search), every contact.
XML_PHYSICS = {
    "timestep": None,
    "solver_iterations": None,
    "solver_ls_iterations": None,
    "max_contact_points": None,
}

# EnvConfig fields added after runs were stored, with the value that rebuilds
# those runs' env: a config.json without the field was trained without it.
FIELDS_ADDED_LATER = {
    "max_contact_points": None,
    "collision_penalty": 0.0,
    "obstacle_clearance": 0.0,
    "obstacle_block_clearance": 0.0,
    "obstacle_ghost": False,
}

# Named physics settings (EnvConfig overrides, each relative to the XML's)
# that the benchmarks compare for speed, parity and the scripted expert.
_VARIANT_CHANGES: dict[str, dict] = {
    "xml": {},
    "dt0.01x4": {"timestep": 0.01},
    "iter2/4": {"solver_iterations": 2, "solver_ls_iterations": 4},
    "dt0.01x4,iter2/4": {"timestep": 0.01, "solver_iterations": 2, "solver_ls_iterations": 4},
    "dt0.008x5": {"timestep": 0.008},
    # Fewer Newton line-search steps or iterations: the solver is about half a
    # substep (benchmarks/stage_cost.py).
    "iter4/ls4": {"solver_ls_iterations": 4},
    "iter3/ls6": {"solver_iterations": 3, "solver_ls_iterations": 6},
    "dt0.008x5,iter4/ls4": {"timestep": 0.008, "solver_ls_iterations": 4},
    # Fewer contact rows: at most N contacts per condim group, the deepest.
    # Under the scripted expert at most 8 condim-3 contacts are active at
    # once, under random actions at most 16 (fingers and palm on the table).
    "contacts12": {"max_contact_points": 12},  # EnvConfig's defaults
    "contacts16": {"max_contact_points": 16},
    # The defaults until the lift was seen to come late on it (RESULTS.md).
    "dt0.008x5,contacts12": {"timestep": 0.008, "max_contact_points": 12},
}
PHYSICS_VARIANTS: dict[str, dict] = {
    name: {**XML_PHYSICS, **changes} for name, changes in _VARIANT_CHANGES.items()
}
