"""Critic target, critic and actor losses against a numpy re-computation; polyak."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from ddpg_jax import losses
from ddpg_jax import normalizer as norm_lib
from ddpg_jax.config import DDPGConfig
from ddpg_jax.networks import make_networks
from ddpg_jax.training import polyak_update

OBS, GOAL, ACT, B = 3, 2, 2, 5


@pytest.fixture(scope="module")
def setup():
    config = DDPGConfig(hidden_sizes=(4, 3))
    networks = make_networks(OBS, GOAL, ACT, config)
    keys = jax.random.split(jax.random.PRNGKey(0), 2)
    actor, critic = networks.init(keys[0])
    target_actor, target_critic = networks.init(keys[1])
    rng = np.random.default_rng(0)
    normalizer = norm_lib.update_normalizer(
        norm_lib.init_normalizer(OBS, GOAL),
        jnp.asarray(rng.normal(1.0, 2.0, (64, OBS)), jnp.float32),
        jnp.asarray(rng.normal(-1.0, 0.5, (64, GOAL)), jnp.float32),
        clip_obs=200.0,
        eps=0.01,
    )
    batch = {
        "observation": jnp.asarray(rng.normal(size=(B, OBS)), jnp.float32),
        "next_observation": jnp.asarray(rng.normal(size=(B, OBS)), jnp.float32),
        "goal": jnp.asarray(rng.normal(size=(B, GOAL)), jnp.float32),
        "action": jnp.asarray(rng.uniform(-1, 1, (B, ACT)), jnp.float32),
        "reward": jnp.asarray([0.0, -1.0, -1.0, 0.0, -1.0], jnp.float32),
    }
    params = dict(
        actor=actor, critic=critic, target_actor=target_actor, target_critic=target_critic
    )
    return networks, params, normalizer, batch


def np_inputs(normalizer, obs, goal):
    def one(x, mean, std):
        return np.clip((np.clip(x, -200, 200) - np.asarray(mean)) / np.asarray(std), -5, 5)

    return np.concatenate(
        [
            one(obs, normalizer.mean["observation"], normalizer.std["observation"]),
            one(goal, normalizer.mean["goal"], normalizer.std["goal"]),
        ],
        axis=-1,
    )


def np_mlp(params, x):
    layers = params["params"]
    names = sorted(layers, key=lambda n: int(n.split("_")[1]))
    for i, name in enumerate(names):
        x = x @ np.asarray(layers[name]["kernel"]) + np.asarray(layers[name]["bias"])
        if i < len(names) - 1:
            x = np.maximum(x, 0)
    return x


def np_policy(params, normalizer, obs, goal):
    return np.tanh(np_mlp(params, np_inputs(normalizer, obs, goal)))


def np_q(params, normalizer, obs, goal, action):
    x = np.concatenate([np_inputs(normalizer, obs, goal), action], axis=-1)
    return np_mlp(params, x)[:, 0]


def np_batch(batch):
    return {k: np.asarray(v) for k, v in batch.items()}


@pytest.mark.parametrize("clip_target", [True, False])
def test_critic_target_and_loss(setup, clip_target):
    networks, p, normalizer, batch = setup
    gamma = 0.9
    b = np_batch(batch)
    next_action = np_policy(p["target_actor"], normalizer, b["next_observation"], b["goal"])
    next_q = np_q(p["target_critic"], normalizer, b["next_observation"], b["goal"], next_action)
    y = b["reward"] + gamma * next_q
    if clip_target:
        y = np.clip(y, -1 / (1 - gamma), 0.0)
    q = np_q(p["critic"], normalizer, b["observation"], b["goal"], b["action"])

    kwargs = dict(networks=networks, gamma=gamma, clip_target=clip_target)
    target = losses.critic_target(
        p["target_actor"], p["target_critic"], normalizer, batch, **kwargs
    )
    np.testing.assert_allclose(target, y, rtol=1e-5, atol=1e-5)
    loss, aux = losses.critic_loss(
        p["critic"], p["target_actor"], p["target_critic"], normalizer, batch, **kwargs
    )
    np.testing.assert_allclose(loss, np.mean((q - y) ** 2), rtol=1e-5)
    np.testing.assert_allclose(aux["q"], q.mean(), rtol=1e-5, atol=1e-6)


def test_critic_target_clipping_bounds(setup):
    networks, p, normalizer, batch = setup
    gamma = 0.5
    # Rewards far outside what γ·Q' can offset: targets land on the bounds 0 and −1/(1−γ).
    batch = {**batch, "reward": jnp.asarray([50.0, -50.0, 50.0, -50.0, -1.0], jnp.float32)}
    kwargs = dict(networks=networks, gamma=gamma)
    clipped = losses.critic_target(
        p["target_actor"], p["target_critic"], normalizer, batch, clip_target=True, **kwargs
    )
    np.testing.assert_allclose(clipped[:4], [0.0, -2.0, 0.0, -2.0])
    raw = losses.critic_target(
        p["target_actor"], p["target_critic"], normalizer, batch, clip_target=False, **kwargs
    )
    assert raw[0] > 40 and raw[1] < -40


def test_critic_gradient_ignores_the_target(setup):
    networks, p, normalizer, batch = setup
    grad_target = jax.grad(
        lambda tc: losses.critic_loss(
            p["critic"],
            p["target_actor"],
            tc,
            normalizer,
            batch,
            networks=networks,
            gamma=0.9,
            clip_target=False,
        )[0]
    )(p["target_critic"])
    for leaf in jax.tree.leaves(grad_target):
        np.testing.assert_array_equal(leaf, 0.0)


def test_actor_loss(setup):
    networks, p, normalizer, batch = setup
    b = np_batch(batch)
    action = np_policy(p["actor"], normalizer, b["observation"], b["goal"])
    q = np_q(p["critic"], normalizer, b["observation"], b["goal"], action)
    expected = -q.mean() + 2.0 * np.mean(action**2)
    loss, aux = losses.actor_loss(
        p["actor"], p["critic"], normalizer, batch, networks=networks, action_l2=2.0
    )
    np.testing.assert_allclose(loss, expected, rtol=1e-5)
    np.testing.assert_allclose(aux["q_policy"], q.mean(), rtol=1e-5, atol=1e-6)
    assert np.all(np.abs(action) <= 1)


def test_make_losses_binds_hyper_parameters(setup):
    networks, p, normalizer, batch = setup
    critic_fn, actor_fn = losses.make_losses(networks, gamma=0.9, clip_target=True, action_l2=1.0)
    direct = losses.critic_loss(
        p["critic"],
        p["target_actor"],
        p["target_critic"],
        normalizer,
        batch,
        networks=networks,
        gamma=0.9,
        clip_target=True,
    )[0]
    bound = critic_fn(p["critic"], p["target_actor"], p["target_critic"], normalizer, batch)[0]
    assert bound == direct
    assert np.isfinite(actor_fn(p["actor"], p["critic"], normalizer, batch)[0])


def test_polyak_update_by_hand():
    target = {"w": jnp.asarray([1.0, 2.0]), "b": jnp.asarray(-4.0)}
    online = {"w": jnp.asarray([3.0, 0.0]), "b": jnp.asarray(6.0)}
    new = polyak_update(target, online, polyak=0.96)
    np.testing.assert_allclose(new["w"], [0.96 * 1 + 0.04 * 3, 0.96 * 2], rtol=1e-6)
    np.testing.assert_allclose(new["b"], 0.96 * -4 + 0.04 * 6, rtol=1e-6)


def test_bfloat16_networks_keep_float32_parameters_and_outputs():
    """Mixed precision: the same parameters give outputs close to float32's, in float32."""
    f32 = make_networks(OBS, GOAL, ACT, DDPGConfig(hidden_sizes=(64, 64)))
    bf16 = make_networks(
        OBS, GOAL, ACT, DDPGConfig(hidden_sizes=(64, 64), compute_dtype="bfloat16")
    )
    actor, critic = f32.init(jax.random.PRNGKey(3))
    _, bf16_critic = bf16.init(jax.random.PRNGKey(3))
    assert all(x.dtype == jnp.float32 for x in jax.tree.leaves(bf16_critic))
    normalizer = norm_lib.init_normalizer(OBS, GOAL)
    rng = np.random.default_rng(1)
    obs = jnp.asarray(rng.normal(size=(32, OBS)), jnp.float32)
    goal = jnp.asarray(rng.normal(size=(32, GOAL)), jnp.float32)
    a32, a16 = (n.policy(actor, normalizer, obs, goal) for n in (f32, bf16))
    q32, q16 = (n.q_value(critic, normalizer, obs, goal, a32) for n in (f32, bf16))
    assert a16.dtype == jnp.float32 and q16.dtype == jnp.float32
    np.testing.assert_allclose(a16, a32, atol=3e-2)
    np.testing.assert_allclose(q16, q32, atol=3e-2 * float(jnp.max(jnp.abs(q32))) + 1e-2)
    assert float(jnp.max(jnp.abs(q16 - q32))) > 0  # bfloat16 did compute


def test_bfloat16_critic_head_keeps_float32_resolution_of_q():
    """The output layer computes in float32: a Q of -31.3 is not rounded to
    bfloat16's -31.25 (steps of 0.125 there), whatever the hidden layers do."""
    bf16 = make_networks(OBS, GOAL, ACT, DDPGConfig(hidden_sizes=(8,), compute_dtype="bfloat16"))
    _, critic = bf16.init(jax.random.PRNGKey(0))
    head = critic["params"]["Dense_1"]
    head["kernel"] = jnp.zeros_like(head["kernel"])
    head["bias"] = jnp.full_like(head["bias"], -31.3)
    assert float(jnp.asarray(-31.3, jnp.bfloat16)) == -31.25
    q = bf16.q_value(
        critic,
        norm_lib.init_normalizer(OBS, GOAL),
        jnp.ones((2, OBS)),
        jnp.ones((2, GOAL)),
        jnp.zeros((2, ACT)),
    )
    np.testing.assert_allclose(q, -31.3, rtol=1e-7)


def test_compute_dtype_is_validated():
    with pytest.raises(ValueError, match="compute_dtype"):
        DDPGConfig(compute_dtype="float16")
