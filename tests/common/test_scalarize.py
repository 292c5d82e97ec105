"""`scalarize`: the values of the function it re-traces, on the primitives and on the FDC step's variants.

Evaluated eagerly (every entry a constant, folded while tracing), so nothing is compiled here; the
compiled rollout is checked against the array one in tests/sim/test_rollout_scalar.py.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from fdc_jax.common.scalarize import scalarize
from fdc_jax.control.config import mode
from fdc_jax.control.fdc import fdc
from fdc_jax.control.gains import paper
from fdc_jax.control.limits import make_limits, paper_limits
from fdc_jax.control.targets import TargetSample
from fdc_jax.model import so3
from fdc_jax.model.chain import site_pose
from fdc_jax.model.ik import HOME
from fdc_jax.model.robot import REAL_MODEL, load_robot
from testlib import REPO

RTOL = 1e-12  # float64: only the order of sums differs


def _close(a, b):
    for x, y in zip(jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b), strict=True):
        x, y = np.asarray(x), np.asarray(y)
        assert x.shape == y.shape and x.dtype == y.dtype
        np.testing.assert_allclose(x, y, rtol=RTOL, atol=RTOL * max(1.0, float(np.abs(y).max(initial=0.0))))


def _mixed(x, A, i):
    """Every kind of operation the transform handles, on a (3,) x, a (3, 3) A and an integer i."""
    B = A @ A.T + jnp.einsum("ij,jk->ik", A, jnp.eye(3))  # dots, a constant identity (structural zeros)
    y = jnp.concatenate([x[1:], x[:1]]) * jnp.diagonal(B)  # slices, concatenate, a gather
    z = jax.lax.cond(x[0] > 0, lambda v: v**2, lambda v: -v, y)  # a traced branch
    w = jax.lax.dynamic_slice(jnp.pad(z, (1, 2)), (i,), (3,))  # traced start
    k = jnp.argmax(jnp.abs(x))
    return (jnp.sum(B, axis=0), jnp.max(A), jnp.min(A, axis=1), w, k, so3.safe_norm(x),
            jnp.where(x > 0, jnp.sqrt(jnp.abs(x)), jnp.arctan2(x, 1.0 + x**2)), B.T.reshape(9)[::2], x.astype(jnp.float32))


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_primitives_keep_their_values(sign):
    with jax.enable_x64(True):
        x = sign * jnp.array([0.3, -1.2, 0.7])
        A = jnp.array([[1.0, 2.0, -0.5], [0.1, 0.0, 3.0], [-2.0, 0.4, 1.5]])
        for i in (0, 2, 5):  # 5 is past the end: clamped as lax clamps it
            _close(scalarize(_mixed)(x, A, jnp.int32(i)), _mixed(x, A, jnp.int32(i)))


def test_jitted_and_vmapped_match():
    with jax.enable_x64(True):
        xs = jax.random.normal(jax.random.key(0), (5, 3))
        A = jnp.arange(9.0).reshape(3, 3) / 7
        f = lambda x: _mixed(x, A, jnp.int32(1))[:4]  # noqa: E731
        _close(jax.jit(jax.vmap(scalarize(f)))(xs), jax.vmap(f)(xs))


def test_unsupported_primitive_is_named():
    loop = lambda x: jax.lax.fori_loop(0, 3, lambda _, v: v * 2, x)  # noqa: E731
    with pytest.raises(NotImplementedError, match="primitive 'scan' is not supported"):
        scalarize(loop)(jnp.ones(2))


def _target(robot, dtype):
    p, R = site_pose(robot, jnp.asarray(HOME, dtype))
    v = jnp.array([0.05, -0.02, 0.1], dtype)
    return TargetSample(p=p + jnp.array([0.02, 0.01, -0.03], dtype), R=R @ so3.axis_angle(jnp.array([0.0, 0.6, 0.8]),
                        jnp.asarray(0.2, dtype)), v=v, w=-v, a=0.1 * v, dw=0.2 * v)


CASES = {  # name: (mode, overrides)
    "JD+CFS": ("JD+CFS", {}),
    "FDC with NRIC": ("FDC", {}),
    "paper saturation": ("JD+CFS", dict(saturation="paper")),
    "constraint saturation": ("JD+CFS", dict(saturation="constraint_smooth")),
    "governor jerk": ("JD+CFS", dict(governor="jerk")),
    "explicit PD": ("JD", dict(impedance="explicit")),
}


@pytest.mark.parametrize("case", CASES)
def test_fdc_step_keeps_its_values(case):
    name, overrides = CASES[case]
    with jax.enable_x64(True):
        cfg = mode(name, backend="chain", **overrides)
        nominal = load_robot(dtype=jnp.float64)
        real = load_robot(REAL_MODEL, dtype=jnp.float64) if cfg.nric else None
        ctrl = fdc(nominal, real, paper(), cfg, paper_limits())
        state = ctrl.init(jnp.asarray(HOME))
        state = state._replace(qd=jnp.linspace(-0.3, 0.4, 6), qr=state.qr + 1e-3, qdr=jnp.full(6, 0.05))
        target = _target(nominal, jnp.float64)
        _close(scalarize(ctrl.step)(state, target), ctrl.step(state, target))


def test_a_redundant_arm_keeps_its_values():
    """A 7-DOF arm: the null-space posture term of `control.nullspace` too."""
    with jax.enable_x64(True):
        arm = load_robot(REPO / "models" / "iiwa14.xml", dtype=jnp.float64)
        limits = make_limits(np.full(7, 85.0), np.full(7, 300.0))
        ctrl = fdc(arm, None, paper(nv=7), mode("JD+CFS", backend="chain"), limits)
        q0 = jnp.array([0.1, 0.5, -0.2, -1.2, 0.3, 0.8, 0.0])
        state = ctrl.init(q0)._replace(qd=jnp.linspace(-0.2, 0.2, 7), q_rest=q0 + 0.1)
        target = _target(arm, jnp.float64)
        _close(scalarize(ctrl.step)(state, target), ctrl.step(state, target))
