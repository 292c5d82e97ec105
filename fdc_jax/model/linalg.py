"""Small dense linear algebra written for one example, unrolled over the static matrix size.

Every function here takes one small matrix (n x n or 6 x n, n known when tracing) and loops in
Python over its entries, so each operation it emits is a scalar operation per example. Under
`jax.vmap` each becomes one elementwise operation over the batch, which XLA fuses into a few
vectorised loops: no per-example LAPACK call, no batched `dot` on 6 x 6 operands. For a single
example, or for n far above 10, `jnp.linalg` is the better choice. Matrix-vector products stay
jnp's `@` (XLA's batched dot; unrolled sums over batch-first column slices cost copies): the
timings behind that are in benchmarks/RESULTS.md, "Robot terms".

- `cholesky`, `cho_solve`, `spd_solve`: A = L L^T and A x = b for a symmetric positive-definite A;
- `det`: the signed determinant by LU with partial pivoting done by selects, exact derivatives at
  structural zeros;
- `manipulability`: Yoshikawa's sqrt(det(J J^T)) of a 6 x n Jacobian;
- `full_precision`: a decorator that traces every matrix product of a function at full float32
  precision (GPUs default to TF32 passes).

Gradients are those of the unrolled arithmetic (reverse mode differentiates the loops).
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp


def full_precision(fn):
    """`fn` with every matrix product it traces at full precision ("highest").

    On GPUs a float32 `@` defaults to TF32 tensor-core passes: a 10-bit mantissa, a relative
    rounding of 2^-11 = 5e-4 per product against float32's 6e-8, so terms that compose many
    products fail the float32 tolerance against MuJoCo C (`fdc_jax.model.mujoco_reference.RTOL_F32`).
    What TF32 did to the robot terms and to a tuning loss on an H100: benchmarks/RESULTS.md,
    "Robot terms" and "Gradient of a rollout". XLA's CPU backend computes products at full
    precision whatever the setting, so on CPUs nothing changes. The setting is read when an
    operation is traced, so decorating the public entry points (robot terms, controller steps,
    rollouts) covers everything they call, derivatives included.
    """
    @functools.wraps(fn)
    def wrapped(*args, **kwargs):
        with jax.default_matmul_precision("highest"):
            return fn(*args, **kwargs)
    return wrapped


def _sum(terms):
    """Left-to-right sum of a non-empty list of arrays (keeps the unrolled graph flat)."""
    out = terms[0]
    for t in terms[1:]:
        out = out + t
    return out


def _stack(entries) -> jax.Array:
    """A matrix from a nested list of scalars."""
    return jnp.stack([jnp.stack(row) for row in entries])


def _cholesky_entries(A: jax.Array) -> tuple[list, list]:
    """The entries L[i][j] (j <= i) of the Cholesky factor of A, and the inverses of its diagonal."""
    n = A.shape[0]
    L = [[None] * n for _ in range(n)]
    inv = [None] * n
    for j in range(n):
        d = A[j, j] - _sum([L[j][k] * L[j][k] for k in range(j)] or [jnp.zeros_like(A[j, j])])
        L[j][j] = jnp.sqrt(d)
        inv[j] = 1.0 / L[j][j]
        for i in range(j + 1, n):
            s = A[i, j] - _sum([L[i][k] * L[j][k] for k in range(j)] or [jnp.zeros_like(A[i, j])])
            L[i][j] = s * inv[j]
    return L, inv


def _triangular_solves(L: list, inv: list, b: jax.Array) -> jax.Array:
    """x with L L^T x = b: forward substitution L y = b, then backward L^T x = y."""
    n = len(inv)
    y = [None] * n
    for i in range(n):
        y[i] = (b[i] - _sum([L[i][k] * y[k] for k in range(i)] or [jnp.zeros_like(b[i])])) * inv[i]
    x = [None] * n
    for i in reversed(range(n)):
        x[i] = (y[i] - _sum([L[k][i] * x[k] for k in range(i + 1, n)] or [jnp.zeros_like(b[i])])) * inv[i]
    return jnp.stack(x)


def cholesky(A: jax.Array) -> jax.Array:
    """Lower-triangular L with A = L L^T, for a symmetric positive-definite A (n, n).

    Reads only the lower triangle of A. Not positive-definite: NaN, like `jnp.linalg.cholesky`.
    """
    n = A.shape[0]
    L, _ = _cholesky_entries(A)
    zero = jnp.zeros_like(A[0, 0])
    return _stack([[L[i][j] if j <= i else zero for j in range(n)] for i in range(n)])


def cho_solve(L: jax.Array, b: jax.Array) -> jax.Array:
    """x with L L^T x = b for a lower-triangular L (n, n) and b (n,)."""
    n = L.shape[0]
    entries = [[L[i, j] for j in range(n)] for i in range(n)]
    return _triangular_solves(entries, [1.0 / L[i, i] for i in range(n)], b)


@jax.custom_jvp
def spd_solve(A: jax.Array, b: jax.Array) -> jax.Array:
    """Solve A x = b for a symmetric positive-definite A (n, n) by Cholesky; b (n,).

    The solve of eqs. (1) and (11) (M qddot = ..., M_bar qddot = ...). Not positive-definite: NaN.
    Reads the lower triangle of A. Its derivative is the implicit one, dx = A^-1 (db - dA x), two
    triangular solves with the same factor (so reverse mode does not differentiate through the
    factorisation); it assumes dA symmetric, as it is for A = M or M_bar.
    """
    L, inv = _cholesky_entries(A)
    return _triangular_solves(L, inv, b)


@spd_solve.defjvp
def _spd_solve_jvp(primals, tangents):
    A, b = primals
    dA, db = tangents
    L, inv = _cholesky_entries(A)
    x = _triangular_solves(L, inv, b)
    return x, _triangular_solves(L, inv, db - dA @ x)


def _lu_pivots(A: jax.Array):
    """(sign, pivots) of A = P L U by Gaussian elimination with partial pivoting, A (n, n).

    The row swaps are selects (`jnp.where` on |pivot| comparisons), so every branch is elementwise
    under `vmap`. Each branch computes det A exactly up to rounding in a neighbourhood of A, so the
    derivative is the true one wherever the chosen pivots are non-zero, structural zeros of A
    included (a Givens or Householder QR has no valid derivative when the pair it rotates is
    exactly zero).
    """
    n = A.shape[0]
    rows = [[A[i, j] for j in range(n)] for i in range(n)]
    sign = jnp.ones_like(A[0, 0])
    pivots = []
    for k in range(n):
        for i in range(k + 1, n):  # bring the largest |entry| of column k to row k
            swap = jnp.abs(rows[i][k]) > jnp.abs(rows[k][k])
            for j in range(k, n):
                rows[k][j], rows[i][j] = (jnp.where(swap, rows[i][j], rows[k][j]),
                                          jnp.where(swap, rows[k][j], rows[i][j]))
            sign = jnp.where(swap, -sign, sign)
        pivot = rows[k][k]
        inv = 1.0 / jnp.where(pivot == 0, 1.0, pivot)  # a zero pivot: the column is zero, det A = 0
        pivots.append(pivot)
        for i in range(k + 1, n):
            f = rows[i][k] * inv
            for j in range(k + 1, n):
                rows[i][j] = rows[i][j] - f * rows[k][j]
    return sign, pivots


def det(A: jax.Array) -> jax.Array:
    """Signed determinant of a square A (n, n): sign(P) prod diag U of A = P L U.

    Partial pivoting by selects, so a zero or tiny leading entry (a structural zero of a Jacobian)
    is no problem; agrees with `jnp.linalg.det` to rounding.
    """
    if A.shape[0] != A.shape[1]:
        raise ValueError(f"det: expected a square matrix, got shape {A.shape}")
    sign, pivots = _lu_pivots(A)
    out = sign
    for p in pivots:
        out = out * p
    return out


def manipulability(J: jax.Array) -> jax.Array:
    """Yoshikawa's manipulability w = sqrt(det(J J^T)) of a (m, n) Jacobian, m <= n.

    For a square J it equals |det J|. Its gradient is exact where w > 0 and zero at w = 0 (the
    double-`where` guard on the square root).
    """
    m, n = J.shape
    if m > n:
        raise ValueError(f"manipulability: expected a (m, n) Jacobian with m <= n, got shape {J.shape}")
    d = det(J @ J.T)
    pos = d > 0
    return jnp.where(pos, jnp.sqrt(jnp.where(pos, d, 1.0)), 0.0)
