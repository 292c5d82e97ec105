"""A box-constrained convex QP in JAX: a fixed number of projected-Newton active-set iterations.

.. math::
    \\min_x \\tfrac12 x^T H x + c^T x \\quad \\text{s.t.} \\quad l \\le x \\le u

for a small symmetric positive-definite H (n <= a few tens). Written for one problem; vmap
batches it (no data-dependent control flow, a fixed iteration count).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

BOX_QP_ITERATIONS = 12  # active-set passes; a 6-7 variable IK problem settles in 2-5


def box_qp_residual(H, c, lb, ub, x) -> jax.Array:
    """KKT residual of `box_qp`: |x - clip(x - (H x + c), lb, ub)|_inf (0 exactly at the optimum).

    Args:
      H: (n, n) SPD Hessian.
      c: (n,) linear term.
      lb: (n,) lower bounds.
      ub: (n,) upper bounds (>= lb).
      x: (n,) a candidate.

    Returns:
      () the residual, in x's unit.
    """
    return jnp.max(jnp.abs(x - jnp.clip(x - (H @ x + c), lb, ub)))


def box_qp(H, c, lb, ub, iterations: int = BOX_QP_ITERATIONS) -> jax.Array:
    """Solve the box QP by projected Newton steps on the free set (Bertsekas 1982, fixed count).

    Start from the clipped unconstrained minimiser; each pass fixes the variables that sit on a
    bound with the gradient pushing outward, solves the Newton system of the others with the fixed
    ones held, and clips:

    .. math::
        A = \\{ i : x_i \\le l_i, g_i > 0 \\} \\cup \\{ i : x_i \\ge u_i, g_i < 0 \\}, \\quad
        H_{FF} x_F = -(c_F + H_{FA} x_A), \\quad x \\leftarrow \\mathrm{clip}(x, l, u)

    with g = H x + c. For an SPD H and a non-empty box the fixed point is the optimum (KKT). An
    empty box (l_i > u_i) is shrunk to u_i: the upper bound wins. The result is always inside the
    box; how far from optimal it is after `iterations` passes is `box_qp_residual`.

    Args:
      H: (n, n) SPD Hessian.
      c: (n,) linear term.
      lb: (n,) lower bounds (-inf allowed).
      ub: (n,) upper bounds (inf allowed).
      iterations: passes after the first clipped solve (static).

    Returns:
      (n,) x inside [min(lb, ub), ub].
    """
    lb = jnp.minimum(lb, ub)
    eye = jnp.eye(H.shape[0], dtype=H.dtype)
    x = jnp.clip(jnp.linalg.solve(H, -c), lb, ub)

    def one(_, x):
        g = H @ x + c
        fixed = ((x <= lb) & (g > 0)) | ((x >= ub) & (g < 0))
        free = ~fixed
        Hm = jnp.where(free[:, None] & free[None, :], H, 0.0) + jnp.where(fixed, 1.0, 0.0) * eye
        rhs = jnp.where(free, -(c + H @ jnp.where(fixed, x, 0.0)), x)
        return jnp.clip(jnp.linalg.solve(Hm, rhs), lb, ub)

    return jax.lax.fori_loop(0, iterations, one, x)
