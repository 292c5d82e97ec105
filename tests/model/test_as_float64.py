"""`ik.as_float64` casts a model once and reuses the cast: same values as a fresh cast, float64
leaves, one cast per model, none shared between models or between x64 on and off."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from fdc_jax.model import ik
from fdc_jax.model.robot import MODELS_DIR, cast_model, load_robot


def _float_leaves(model):
    return [x for x in jax.tree_util.tree_leaves(model) if isinstance(x, jax.Array) and jnp.issubdtype(x.dtype, jnp.floating)]


def test_cast_once_per_model_and_equal_to_a_fresh_cast():
    a = load_robot(MODELS_DIR / "indy7.xml", dtype=jnp.float32)
    b = load_robot(MODELS_DIR / "indy7_real.xml", dtype=jnp.float32)
    with jax.enable_x64(True):
        a1, a2, b1 = ik.as_float64(a), ik.as_float64(a), ik.as_float64(b)
        fresh = cast_model(a.model, jnp.float64)
    assert a1.model is a2.model  # reused
    assert b1.model is not a1.model  # another model, another cast
    leaves = _float_leaves(a1.model)
    assert leaves and all(x.dtype == jnp.float64 for x in leaves)
    for x, y in zip(leaves, _float_leaves(fresh)):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))
    assert a1.site_id == a.site_id and a1.nv == a.nv


def test_no_cast_made_without_x64_is_reused_under_x64():
    r = load_robot(MODELS_DIR / "indy7.xml", dtype=jnp.float32)
    with jax.enable_x64(False):
        off = ik.as_float64(r)  # float64 is unavailable: the leaves stay float32
    with jax.enable_x64(True):
        on = ik.as_float64(r)
    assert on.model is not off.model
    assert all(x.dtype == jnp.float64 for x in _float_leaves(on.model))
