"""DDPGConfig: validation names the field, presets hold the documented values."""

import dataclasses

import pytest

from ddpg_jax.config import DDPGConfig, default_config, paper_config, paper_epochs, preset


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("hidden_sizes", ()),
        ("hidden_sizes", (64, 0)),
        ("actor_lr", 0.0),
        ("critic_lr", -1e-3),
        ("max_grad_norm", 0.0),
        ("batch_size", 0),
        ("n_batches", 1.5),
        ("n_cycles", 0),
        ("num_envs", -2),
        ("rollouts_per_cycle", 0),
        ("n_test_rollouts", 0),
        ("polyak", 1.0),
        ("polyak", -0.1),
        ("target_update_every", 0),
        ("gamma", 1.0),
        ("gamma", 0.0),
        ("action_l2", -1.0),
        ("clip_obs", 0.0),
        ("norm_clip", float("nan")),
        ("norm_eps", 0.0),
        ("replay_strategy", "episode"),
        ("replay_k", -1),
        ("buffer_size", 0),
        ("noise_type", "uniform"),
        ("noise_eps", -0.2),
        ("random_eps", 1.5),
        ("ou_theta", 2.0),
        ("ou_sigma", -1.0),
    ],
)
def test_invalid_value_raises_naming_the_field(field, value):
    with pytest.raises(ValueError, match=rf"DDPGConfig\.{field} "):
        DDPGConfig(**{field: value})


def test_buffer_smaller_than_one_cycle_raises_naming_the_field():
    config = DDPGConfig(num_envs=64, rollouts_per_cycle=2, buffer_size=1000)
    with pytest.raises(ValueError, match="buffer_size"):
        config.capacity_episodes(episode_length=10)
    assert DDPGConfig(num_envs=4, buffer_size=1005).capacity_episodes(10) == 100


def test_paper_preset_matches_the_paper():
    config = paper_config()
    assert config.hidden_sizes == (256, 256, 256)
    assert (config.actor_lr, config.critic_lr) == (1e-4, 1e-4)
    assert config.buffer_size == 1_000_000
    assert config.polyak == 0.96
    assert config.action_l2 == 1.0
    assert config.clip_obs == 200.0
    assert config.gamma == 0.98
    assert (config.n_cycles, config.n_batches, config.batch_size) == (50, 40, 256)
    assert (config.num_envs, config.n_test_rollouts) == (2, 10)
    assert (config.random_eps, config.noise_eps) == (0.3, 0.2)
    assert (config.replay_strategy, config.replay_k) == ("future", 4)
    assert config.future_p == pytest.approx(0.8)
    # One polyak step per 40 updates: at 2 envs, one per cycle after its updates.
    assert config.target_update_every == 40 == config.n_batches


def test_paper_preset_keeps_its_update_to_data_ratio_and_budget_at_any_num_envs():
    # 40 updates per cycle of 2 episodes, 500 epochs of 50 cycles: 5e4 episodes, 1e6 updates.
    assert paper_epochs(paper_config()) == 500
    for num_envs, rollouts, n_cycles in [(8, 1, 50), (250, 1, 10), (100, 2, 5)]:
        config = paper_config(num_envs=num_envs, rollouts_per_cycle=rollouts, n_cycles=n_cycles)
        episodes = num_envs * rollouts
        assert config.n_batches == 20 * episodes
        epochs = paper_epochs(config)
        assert epochs * n_cycles * episodes == 50_000  # these sizes divide the budget
        assert epochs * n_cycles * config.n_batches == 1_000_000
        # ... and its 25,000 polyak steps: one per 40 updates, not one per cycle.
        assert 1_000_000 // config.target_update_every == 25_000
    assert paper_epochs(paper_config(num_envs=256, n_cycles=10)) == 20  # 19.53, rounded up
    # An explicit n_batches is kept.
    assert paper_config(num_envs=8, n_batches=40).n_batches == 40


def test_default_preset_is_valid_and_gpu_sized():
    config = default_config()
    assert config.num_envs >= 1024
    assert 4096 <= config.batch_size <= 16384
    assert config.gamma is None
    assert config.discount(100) == pytest.approx(0.99)
    assert config.capacity_episodes(100) >= 10 * config.episodes_per_cycle


def test_preset_by_name_with_overrides():
    config = preset("paper", num_envs=8, replay_strategy="none")
    assert config.num_envs == 8 and config.future_p == 0.0
    assert config == dataclasses.replace(
        paper_config(), num_envs=8, n_batches=160, replay_strategy="none"
    )
    with pytest.raises(ValueError, match="preset"):
        preset("fast")


def test_derived_values():
    assert DDPGConfig(replay_k=1).future_p == pytest.approx(0.5)
    assert DDPGConfig(replay_strategy="final", replay_k=4).future_p == pytest.approx(0.8)
    assert DDPGConfig(gamma=0.9).discount(50) == 0.9
    assert DDPGConfig().discount(50) == pytest.approx(0.98)
    assert DDPGConfig(hidden_sizes=[32, 32]).hidden_sizes == (32, 32)
