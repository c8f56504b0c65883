"""Exploration statistics: share of random actions, noise scale, bounds, OU process."""

import functools

import jax
import jax.numpy as jnp
import numpy as np

from ddpg_jax import exploration

N, ACT = 50_000, 3


@functools.cache
def explore(noise_type="gaussian", noise_eps=0.2, random_eps=0.3):
    return jax.jit(
        functools.partial(
            exploration.explore,
            noise_type=noise_type,
            noise_eps=noise_eps,
            random_eps=random_eps,
            ou_theta=0.15,
            ou_sigma=0.2,
        )
    )


def noise0():
    return exploration.init_noise_state(N, ACT)


def test_share_of_random_actions_is_random_eps():
    base = jnp.full((N, ACT), 0.5)
    action, _ = explore(noise_eps=0.0, random_eps=0.3)(jax.random.PRNGKey(0), base, noise0())
    action = np.asarray(action)
    random_rows = np.any(action != 0.5, axis=1)
    assert abs(random_rows.mean() - 0.3) < 5 * np.sqrt(0.3 * 0.7 / N)
    uniform = action[random_rows]
    assert abs(uniform.mean()) < 0.01
    assert abs(uniform.var() - 1 / 3) < 0.01
    assert uniform.min() >= -1 and uniform.max() <= 1


def test_gaussian_noise_scale_is_noise_eps():
    action, noise = explore(noise_eps=0.2, random_eps=0.0)(
        jax.random.PRNGKey(1), jnp.zeros((N, ACT)), noise0()
    )
    action = np.asarray(action)
    assert abs(action.mean()) < 0.005
    assert abs(action.std() - 0.2) < 0.003
    np.testing.assert_array_equal(noise, 0.0)  # Gaussian noise keeps no state


def test_actions_stay_in_bounds():
    base = jnp.asarray(np.random.default_rng(0).choice([-0.99, 0.99], (N, ACT)), jnp.float32)
    action, _ = explore(noise_eps=0.5, random_eps=0.3)(jax.random.PRNGKey(2), base, noise0())
    action = np.asarray(action)
    assert action.min() >= -1 and action.max() <= 1
    assert np.mean(np.abs(action) == 1.0) > 0.2  # clipping happened


def test_ou_noise_is_stationary_with_the_expected_scale_and_memory():
    theta, sigma, envs = 0.15, 0.2, 4000

    @jax.jit
    def run(key):
        def step(x, k):
            x = exploration.ou_step(k, x, theta=theta, sigma=sigma)
            return x, x

        return jax.lax.scan(step, jnp.zeros((envs, 1)), jax.random.split(key, 200))[1]

    xs = np.asarray(run(jax.random.PRNGKey(3)))[100:, :, 0]  # past the transient
    stationary_std = sigma / np.sqrt(1 - (1 - theta) ** 2)
    assert abs(xs.std() - stationary_std) < 0.02 * stationary_std
    lag1 = np.mean(xs[1:] * xs[:-1]) / np.mean(xs**2)
    assert abs(lag1 - (1 - theta)) < 0.01

    base = jnp.zeros((N, ACT))
    state = jnp.full((N, ACT), 0.5)
    action, new_state = explore("ou", random_eps=0.0)(jax.random.PRNGKey(4), base, state)
    np.testing.assert_allclose(np.mean(new_state), 0.5 * (1 - theta), atol=0.005)
    np.testing.assert_allclose(action, np.clip(new_state, -1, 1))
