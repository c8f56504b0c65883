"""Running mean/std against numpy; clipping before and after normalising."""

import functools

import jax
import jax.numpy as jnp
import numpy as np

from ddpg_jax import normalizer as norm_lib

CLIP_OBS, NORM_CLIP, EPS = 200.0, 5.0, 0.01

update = jax.jit(functools.partial(norm_lib.update_normalizer, clip_obs=CLIP_OBS, eps=EPS))
normalize = jax.jit(functools.partial(norm_lib.normalize, clip_obs=CLIP_OBS, norm_clip=NORM_CLIP))


def batches(rng, n):
    obs = rng.normal(size=(n, 4)) * [1.0, 10.0, 0.0, 1.0] + [0.0, 3.0, 7.0, -2.0]
    obs[:, 3] += rng.choice([0.0, 500.0], size=n, p=[0.9, 0.1])  # outliers past clip_obs
    goal = rng.uniform(-2, 2, size=(n, 2))
    return obs.astype(np.float32), goal.astype(np.float32)


def test_running_stats_match_numpy_and_ignore_zero_weights():
    rng = np.random.default_rng(0)
    state = norm_lib.init_normalizer(4, 2)
    seen_obs, seen_goal = [], []
    for n in (100, 1000, 37):
        obs, goal = batches(rng, n)
        weights = (rng.uniform(size=n) < 0.8).astype(np.float32)
        keep = weights > 0
        seen_obs.append(obs[keep])
        seen_goal.append(goal[keep])
        # Rows of weight 0 must not count, whatever they hold: NaN and inf too.
        obs[~keep, 0], obs[~keep, 1], goal[~keep] = np.nan, np.inf, np.nan
        state = update(state, obs, goal, weights=jnp.asarray(weights))
    obs = np.clip(np.concatenate(seen_obs), -CLIP_OBS, CLIP_OBS)
    goal = np.clip(np.concatenate(seen_goal), -CLIP_OBS, CLIP_OBS)
    np.testing.assert_allclose(state.mean["observation"], obs.mean(0), rtol=1e-4, atol=1e-4)
    np.testing.assert_allclose(state.mean["goal"], goal.mean(0), rtol=1e-4, atol=1e-4)
    # std floored at eps (column 2 is constant), as baselines' sqrt(max(eps², var)).
    expected_std = np.maximum(obs.std(0), EPS)
    np.testing.assert_allclose(state.std["observation"], expected_std, rtol=1e-4)
    np.testing.assert_allclose(state.std["goal"], goal.std(0), rtol=1e-4)
    assert int(state.count) == len(obs)

    test_obs, test_goal = batches(rng, 50)
    x = np.asarray(normalize(state, test_obs, test_goal))
    clipped = np.clip(test_obs, -CLIP_OBS, CLIP_OBS)
    expected = np.clip((clipped - obs.mean(0)) / expected_std, -NORM_CLIP, NORM_CLIP)
    np.testing.assert_allclose(x[:, :4], expected, rtol=1e-3, atol=1e-3)
    assert x.shape == (50, 6) and np.abs(x).max() <= NORM_CLIP


def test_batch_of_zero_weight_leaves_state_unchanged():
    state = norm_lib.init_normalizer(4, 2)
    obs, goal = batches(np.random.default_rng(1), 16)
    new = update(state, obs, goal, weights=jnp.zeros(16))
    for a, b in zip(jax.tree.leaves(new), jax.tree.leaves(state), strict=True):
        np.testing.assert_array_equal(a, b)
    # The fresh state normalises to clip(x) (mean 0, std 1).
    np.testing.assert_allclose(
        normalize(state, obs, goal)[:, 4:], np.clip(goal, -NORM_CLIP, NORM_CLIP)
    )
