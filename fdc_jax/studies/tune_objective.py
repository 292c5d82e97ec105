"""What one gradient step of the tuner minimises, given each path's terms (`fdc_jax.studies.tune`).

`combine_terms` turns the members' (f_k, g_k1, g_k2, r_k) into the objective L, what a step
reports (StepAux) and the cotangent of L for the one backward pass; `Multipliers` are its
constraint weights (`initial_multipliers`); `common_direction` is the step of descent "common",
down the tracking term and the tail CVaR at once. Pure functions of arrays: the rollouts that
make the terms are the problem's (`tune.TuneProblem`).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.flatten_util
import jax.numpy as jnp
import numpy as np

from fdc_jax.sim.metrics import cvar
from fdc_jax.studies.config import TuneConfig


class Multipliers(NamedTuple):
    """Constraint weights of the objective (traced, so updating them does not recompile)."""

    lam: jax.Array  # (2,) on the aggregated peak excesses (r_qd - 1)+, (r_qdd - 1)+; (n, 2) per member
    rho: jax.Array  # () [1/s^2] quadratic weight (0 for a fixed penalty)


class StepAux(NamedTuple):
    """What one evaluation of the objective reports."""

    tracking: jax.Array  # () f, normalised tracking error
    violation: jax.Array  # (2,) g, the aggregated peak excesses (per_path: the worst member's)
    n_diverged: jax.Array  # () members masked out
    member_violation: jax.Array  # (n, 2) each member's peak excesses (0 where masked)
    step_taken: jax.Array | None = None  # () make_step: the fraction of adam's update taken (0: none)
    tail: jax.Array | None = None  # () CVaR_alpha of the members' peak ratios (with a tail term; else None)


def common_direction(g_f, g_tail):
    """The descent direction of two objectives at once (tune.descent = "common"), a pytree like theta.

    Each gradient is scaled to unit length first (the tracking term is in log-error units, the
    tail in limit ratios: neither scale means anything to the other), and the direction is the
    point of least norm on the segment between them, which for two unit vectors is their mean,
    d = (g_f / |g_f| + g_tail / |g_tail|) / 2 (the multiple-gradient descent of Desideri, 2012).
    A step along -d lowers both to first order unless they point opposite ways (then d = 0 and
    no step moves), and |d| = cos(phi / 2) shrinks as they disagree (phi, their angle): the
    tracking term may then improve only where the tail does not get worse, the bar of docs/studies.md in
    the small. A zero gradient (no member counted, or a tail that does not move) leaves the other's.
    """
    vf, unravel = jax.flatten_util.ravel_pytree(g_f)
    vt, _ = jax.flatten_util.ravel_pytree(g_tail)
    tiny = jnp.finfo(vf.dtype).tiny
    unit = lambda v: v / jnp.maximum(jnp.linalg.norm(v), tiny)
    uf, ut = unit(vf), unit(vt)
    zero = lambda v: jnp.linalg.norm(v) <= tiny
    d = jnp.where(zero(vt), uf, jnp.where(zero(vf), ut, 0.5 * (uf + ut)))
    return unravel(d)


def combine_terms(terms: jax.Array, ok: jax.Array, mult: Multipliers, aggregate: str = "mean",
             temperature: float = 20.0, tail: tuple[float, float, float] = (0.0, 1.0, 0.0)):
    """L, StepAux and the per-member cotangent dL/dterms (n, 4) from member terms (n, 4) (f_k, g_k1,
    g_k2, r_k; a (n, 3) array without r_k has no tail term).

    aggregate "mean": g = the members' mean excess; "max": g = (1/T) log sum_k w_k exp(T g_k), a
    smooth maximum over the members (T = `temperature`; between the mean and the max, within
    log(n)/T of the max); "per_path": each member k keeps its own constraint and multiplier row,
    sum_k w_k (lam_k . g_k + rho |g_k|^2 / 2), so every training path must end inside.
    tail = (alpha, target, w), alpha > 0: L += w (CVaR_alpha(r) - target)+, the mean of the worst
    ceil(alpha n) r_k of the members that count (those masked out rank last, at 0).
    """
    alpha, target, weight = tail
    w = ok.astype(terms.dtype) / jnp.maximum(jnp.sum(ok), 1).astype(terms.dtype)  # float32 stays float32
    safe = jnp.where(ok[:, None], terms, 0.0)

    def loss_of(t):
        f, g_k = jnp.sum(w * t[:, 0]), t[:, 1:3]
        if alpha > 0:
            f_pen = weight * jax.nn.relu(cvar(t[:, 3], alpha) - target)
        else:
            f_pen = 0.0
        if aggregate == "per_path":
            pen = jnp.sum(w * (jnp.sum(mult.lam * g_k, axis=1) + 0.5 * mult.rho * jnp.sum(g_k * g_k, axis=1)))
            return f + pen + f_pen, (f, jnp.max(g_k, axis=0))  # reported: the worst member
        if aggregate == "max":
            lw = jnp.where(ok, jnp.log(jnp.maximum(w, jnp.finfo(w.dtype).tiny)), -jnp.inf)[:, None]
            g = jnp.where(jnp.any(ok), jax.nn.logsumexp(temperature * g_k + lw, axis=0) / temperature, 0.0)
        else:
            g = jnp.sum(w[:, None] * g_k, axis=0)
        return f + f_pen + jnp.sum(mult.lam * g) + 0.5 * mult.rho * jnp.sum(g * g), (f, g)

    (loss, (f, g)), cot = jax.value_and_grad(loss_of, has_aux=True)(safe)
    aux = StepAux(f, g, jnp.sum(~ok), safe[:, 1:3], tail=cvar(safe[:, 3], alpha) if alpha > 0 else None)
    return loss, aux, jnp.where(ok[:, None], cot, 0.0)


def initial_multipliers(cfg: TuneConfig, n_train: int | None = None) -> Multipliers:
    """lambda = 0, rho = penalty for the augmented Lagrangian; lambda = penalty, rho = 0 for a fixed
    penalty. lambda is (n_train, 2) for tune.aggregate = "per_path", else (2,)."""
    ts, dtype = cfg.tune, np.dtype(cfg.study.dtype)
    shape = (n_train or 1, 2) if ts.aggregate == "per_path" else (2,)
    if ts.constraint == "augmented_lagrangian":
        return Multipliers(jnp.zeros(shape, dtype), jnp.asarray(ts.penalty, dtype))
    return Multipliers(jnp.full(shape, ts.penalty, dtype), jnp.asarray(0.0, dtype))
