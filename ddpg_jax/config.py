"""Every knob of the DDPG + HER learner, in one frozen dataclass.

Two presets:

* :func:`paper_config`: the hyper-parameters the paper lists for scenario S2
  (the paper's appendix), i.e. openai/baselines HER run by one MPI worker with two
  parallel envs.
* :func:`default_config`: a starting point for thousands of envs on one GPU
  (README, Presets), the fastest to S1 sparse success measured so far on one
  H100 (benchmarks/RESULTS.md, benchmarks/NOTES.md v3): 2048 envs, and 2000
  updates of batch 16384 per cycle, reached 95% test success in 244 s
  (compile included) and 99.3% on 10^5 episodes after 7 epochs. A cycle of
  2048 envs × 100 steps yields 204,800 transitions, a hundred times what 19
  baselines workers collect per cycle, so the learner takes large batches
  (large critic batches keep updates stable and cost little on the GPU, ~0.7
  ms per update at this size on one H100) and many updates per cycle: each
  new transition is replayed ~160 times. On that GPU success tracked the
  number of updates, not of env steps (4096 envs with 1000 updates per cycle
  and 1024 envs with 500 crossed 50% at 20k and 22.5k updates, after 8.2M
  and 4.6M env steps), so halving the envs of the first runs to double the
  updates per second of wall clock paid off. The rest: the baselines
  learning rate 1e-3 (large batches have little gradient noise, so the
  paper's 1e-4 would only slow learning), a polyak step every 40 updates (the
  baselines rate of target updates per gradient step), 5 cycles per epoch
  (a test evaluation every ~25 s) and a buffer of 2e7 transitions (≈98
  cycles, ≈2.8 GB at Fetch sizes; 1e6 would hold only 5 cycles and make the
  learner almost on-policy).
"""

from __future__ import annotations

import dataclasses
import math

REPLAY_STRATEGIES = ("future", "final", "none")
NOISE_TYPES = ("gaussian", "ou")
COMPUTE_DTYPES = ("float32", "bfloat16")


@dataclasses.dataclass(frozen=True)
class DDPGConfig:
    """DDPG + HER hyper-parameters. Invalid values raise ``ValueError`` naming the field."""

    # Networks: hidden layer widths; (256, 256, 256) is the paper's 4 layers in all.
    hidden_sizes: tuple[int, ...] = (256, 256, 256)
    actor_lr: float = 1e-3
    critic_lr: float = 1e-3
    # Global-norm gradient clipping of each network; None: no clipping (baselines).
    max_grad_norm: float | None = None
    # Matmul dtype of both networks; parameters, optimiser states and losses
    # stay float32 ("bfloat16": mixed precision).
    compute_dtype: str = "float32"

    # Learner schedule: an epoch is n_cycles cycles; a cycle is rollouts_per_cycle
    # rollouts of num_envs parallel envs, then n_batches gradient updates.
    batch_size: int = 256
    n_batches: int = 40
    n_cycles: int = 50
    num_envs: int = 2
    rollouts_per_cycle: int = 1
    # Episodes of the deterministic policy per evaluation (make_evaluate's default).
    n_test_rollouts: int = 10

    # Targets. polyak: target ← polyak·target + (1 − polyak)·online.
    polyak: float = 0.95
    # Updates between polyak steps; None: one step per cycle, after its n_batches
    # updates (baselines).
    target_update_every: int | None = None
    # Discount; None: 1 − 1/T (baselines), T the env's episode length.
    gamma: float | None = None
    # Clip critic targets to [reward_min, reward_max] / (1 − γ), the range of any
    # return of such rewards (baselines: [−1/(1−γ), 0] for rewards in [−1, 0]).
    clip_target: bool = True
    # Bounds of one step's reward, for clip_target; None leaves that side open.
    # train.py sets them from the env (mjx_fetch.rewards.reward_range: sparse S2
    # rewards reach −2 − collision_penalty per step, −3 in the default preset).
    reward_min: float | None = -1.0
    reward_max: float | None = 0.0
    # Weight of mean(μ(s)²) in the actor loss.
    action_l2: float = 1.0

    # Inputs: observations and goals clipped to ±clip_obs, normalised with
    # std floored at norm_eps, then clipped to ±norm_clip.
    clip_obs: float = 200.0
    norm_clip: float = 5.0
    norm_eps: float = 0.01

    # Replay: HER strategy, relabelling ratio k (future_p = 1 − 1/(1 + k)),
    # capacity in transitions (rounded down to whole episodes).
    replay_strategy: str = "future"
    replay_k: int = 4
    buffer_size: int = 1_000_000

    # Exploration: noise (Gaussian noise_eps·N(0, 1), or Ornstein-Uhlenbeck),
    # clipped to [-1, 1], then a uniform random action with probability random_eps.
    noise_type: str = "gaussian"
    noise_eps: float = 0.2
    random_eps: float = 0.3
    ou_theta: float = 0.15
    ou_sigma: float = 0.2

    def __post_init__(self):
        object.__setattr__(self, "hidden_sizes", tuple(self.hidden_sizes))
        _check(
            bool(self.hidden_sizes) and all(_is_int(h) and h > 0 for h in self.hidden_sizes),
            "hidden_sizes",
            "must be a non-empty sequence of positive ints",
        )
        for name in ("actor_lr", "critic_lr", "clip_obs", "norm_clip", "norm_eps"):
            _check(_finite(getattr(self, name)) and getattr(self, name) > 0, name, "must be > 0")
        _check(
            self.max_grad_norm is None or (_finite(self.max_grad_norm) and self.max_grad_norm > 0),
            "max_grad_norm",
            "must be None or > 0",
        )
        for name in (
            "batch_size",
            "n_batches",
            "n_cycles",
            "num_envs",
            "rollouts_per_cycle",
            "n_test_rollouts",
            "buffer_size",
        ):
            value = getattr(self, name)
            _check(_is_int(value) and value > 0, name, "must be a positive int")
        _check(_finite(self.polyak) and 0.0 <= self.polyak < 1.0, "polyak", "must be in [0, 1)")
        _check(
            self.target_update_every is None
            or (_is_int(self.target_update_every) and self.target_update_every > 0),
            "target_update_every",
            "must be None or a positive int",
        )
        _check(
            self.gamma is None or (_finite(self.gamma) and 0.0 < self.gamma < 1.0),
            "gamma",
            "must be None or in (0, 1)",
        )
        _check(_finite(self.action_l2) and self.action_l2 >= 0, "action_l2", "must be >= 0")
        for name in ("reward_min", "reward_max"):
            value = getattr(self, name)
            _check(value is None or _finite(value), name, "must be None or a finite number")
        _check(
            self.reward_min is None or self.reward_max is None or self.reward_min < self.reward_max,
            "reward_min",
            "must be below reward_max",
        )
        _check(
            self.replay_strategy in REPLAY_STRATEGIES,
            "replay_strategy",
            f"must be one of {REPLAY_STRATEGIES}",
        )
        _check(_is_int(self.replay_k) and self.replay_k >= 0, "replay_k", "must be an int >= 0")
        _check(self.noise_type in NOISE_TYPES, "noise_type", f"must be one of {NOISE_TYPES}")
        _check(
            self.compute_dtype in COMPUTE_DTYPES,
            "compute_dtype",
            f"must be one of {COMPUTE_DTYPES}",
        )
        _check(_finite(self.noise_eps) and self.noise_eps >= 0, "noise_eps", "must be >= 0")
        _check(
            _finite(self.random_eps) and 0.0 <= self.random_eps <= 1.0,
            "random_eps",
            "must be in [0, 1]",
        )
        _check(
            _finite(self.ou_theta) and 0.0 <= self.ou_theta <= 1.0, "ou_theta", "must be in [0, 1]"
        )
        _check(_finite(self.ou_sigma) and self.ou_sigma >= 0, "ou_sigma", "must be >= 0")

    @property
    def future_p(self) -> float:
        """Probability that a sampled transition gets a relabelled goal."""
        if self.replay_strategy == "none":
            return 0.0
        return 1.0 - 1.0 / (1.0 + self.replay_k)

    @property
    def episodes_per_cycle(self) -> int:
        return self.num_envs * self.rollouts_per_cycle

    def discount(self, episode_length: int) -> float:
        """γ: the configured one, else 1 − 1/T."""
        if self.gamma is not None:
            return self.gamma
        if episode_length < 2:
            raise ValueError("gamma: None needs an episode_length >= 2 (γ = 1 - 1/T)")
        return 1.0 - 1.0 / episode_length

    def target_bounds(self, episode_length: int) -> tuple[float, float]:
        """[reward_min, reward_max] / (1 − γ), ±inf where a bound is None."""
        horizon = 1.0 / (1.0 - self.discount(episode_length))
        low = -math.inf if self.reward_min is None else self.reward_min * horizon
        high = math.inf if self.reward_max is None else self.reward_max * horizon
        return low, high

    def capacity_episodes(self, episode_length: int) -> int:
        """Whole episodes that fit in buffer_size transitions; at least one cycle's worth."""
        capacity = self.buffer_size // episode_length
        if capacity < self.episodes_per_cycle:
            raise ValueError(
                f"buffer_size: {self.buffer_size} transitions hold {capacity} episodes of "
                f"length {episode_length}, fewer than the {self.episodes_per_cycle} "
                "(num_envs × rollouts_per_cycle) that one cycle inserts"
            )
        return capacity


def _check(ok: bool, field: str, message: str) -> None:
    if not ok:
        raise ValueError(f"DDPGConfig.{field} {message}")


def _is_int(value) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _finite(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


# The paper's budget and update-to-data ratio (baselines HER, one worker with two
# rollouts per cycle): 500 epochs × 50 cycles × 2 episodes, and 40 updates of
# 256 per cycle of 2 episodes, i.e. 20 updates per episode collected. Baselines
# takes one polyak step per cycle, after its 40 updates.
PAPER_EPISODES = 500 * 50 * 2
PAPER_UPDATES_PER_EPISODE = 20
PAPER_UPDATES_PER_POLYAK = 40


def paper_config(**overrides) -> DDPGConfig:
    """The paper's S2 hyper-parameters (its appendix); 2 envs unless ``num_envs`` says.

    With more envs (or rollouts per cycle) and no ``n_batches`` given, the
    updates per cycle grow with the episodes a cycle collects, so that the
    paper's 20 updates of 256 per episode (40 per cycle of 2) hold at any
    number of envs: ``n_batches = 20 · num_envs · rollouts_per_cycle``. The
    targets take a polyak step every 40 updates, as the paper's one step per
    cycle of 40, so that at any number of envs the run takes the paper's
    25,000 polyak steps (one step per cycle of 5000 updates would take 200).
    :func:`paper_epochs` gives the epochs of the paper's 5·10^6 env steps.
    """
    values = dict(
        hidden_sizes=(256, 256, 256),
        actor_lr=1e-4,
        critic_lr=1e-4,
        buffer_size=1_000_000,
        polyak=0.96,
        action_l2=1.0,
        clip_obs=200.0,
        gamma=0.98,
        n_cycles=50,
        num_envs=2,
        rollouts_per_cycle=1,
        batch_size=256,
        n_test_rollouts=10,
        random_eps=0.3,
        noise_eps=0.2,
        replay_strategy="future",
        replay_k=4,
    )
    values.update(overrides)
    # n_batches: 40 at the paper's 2 envs, unless given.
    values.setdefault(
        "n_batches", PAPER_UPDATES_PER_EPISODE * values["num_envs"] * values["rollouts_per_cycle"]
    )
    values.setdefault("target_update_every", PAPER_UPDATES_PER_POLYAK)
    return DDPGConfig(**values)


def paper_epochs(config: DDPGConfig) -> int:
    """Epochs of ``config`` that collect the paper's 5·10^4 episodes (rounded up).

    500 at the paper's 2 envs and 50 cycles; e.g. 20 at 250 envs and 10 cycles.
    """
    return math.ceil(PAPER_EPISODES / (config.n_cycles * config.episodes_per_cycle))


def default_config(**overrides) -> DDPGConfig:
    """Thousands of envs on one GPU; see the module docstring for the reasoning."""
    values = dict(
        hidden_sizes=(256, 256, 256),
        actor_lr=1e-3,
        critic_lr=1e-3,
        buffer_size=20_000_000,
        polyak=0.95,
        target_update_every=40,
        gamma=None,
        n_cycles=5,
        num_envs=2048,
        rollouts_per_cycle=1,
        n_batches=2000,
        batch_size=16384,
        n_test_rollouts=1024,
        random_eps=0.3,
        noise_eps=0.2,
        replay_strategy="future",
        replay_k=4,
    )
    values.update(overrides)
    return DDPGConfig(**values)


PRESETS = {"paper": paper_config, "default": default_config}


def preset(name: str, **overrides) -> DDPGConfig:
    """``preset("paper", num_envs=8)``: a named preset with some fields replaced."""
    if name not in PRESETS:
        raise ValueError(f"preset: unknown name {name!r}, expected one of {sorted(PRESETS)}")
    return PRESETS[name](**overrides)
