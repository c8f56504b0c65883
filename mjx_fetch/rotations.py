"""Rotation helpers matching gymnasium_robotics.utils.rotations."""

import jax.numpy as jnp

_EPS4 = float(jnp.finfo(jnp.float64).eps) * 4.0


def mat2euler(mat: jnp.ndarray) -> jnp.ndarray:
    """(..., 3, 3) rotation matrices -> (..., 3) XYZ Euler angles, as the reference env."""
    cy = jnp.sqrt(mat[..., 2, 2] ** 2 + mat[..., 1, 2] ** 2)
    regular = cy > _EPS4
    z = jnp.where(
        regular,
        -jnp.arctan2(mat[..., 0, 1], mat[..., 0, 0]),
        -jnp.arctan2(-mat[..., 1, 0], mat[..., 1, 1]),
    )
    y = -jnp.arctan2(-mat[..., 0, 2], cy)
    x = jnp.where(regular, -jnp.arctan2(mat[..., 1, 2], mat[..., 2, 2]), 0.0)
    return jnp.stack([x, y, z], axis=-1)
