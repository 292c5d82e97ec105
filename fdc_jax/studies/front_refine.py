"""Our contestant of the front comparison: a vmapped Sobol sweep, then batched refinement of its front.

Every trial is one gain set x = (k_scale, f_cut, b0, a) as a point u of the unit cube of log gains
(`fdc_jax.studies.compare_fronts.FrontBench`), evaluated `batch` at a time in one vmapped call. After
`n_sweep` scrambled Sobol trials (the paper's gains first), each round fills one call of `batch` trials
(the bench's call size unless the run gives its own) in one of two ways:

- **Local resampling** (sampling, no gradient; `local_children`). The parents are the training front's
  points with peak <= 1 - margin, spread evenly along it by error (while none is, the trials of least
  peak). Child j is parent j mod m moved by a Gaussian step in u, of radius r_k in each coordinate,
  clipped to the cube. The radius shrinks geometrically over the planned rounds k = 0 .. K - 1:

      r_k = r0 (r1 / r0)^(k / (K - 1)).

  With ``operator = "front"`` the second half of a round's children are drawn along the front instead
  (`front_children`): between two parents adjacent in error, p_i + t (p_{i+1} - p_i) with t ~ U(0, 1), plus a
  Gaussian step of radius r_k / 2, so that the gaps of the front are filled where its points lie.

- **Batched gradient step** (every `grad_every`-th round; 0: never; `gradient_step`). Up to `batch` points
  of the training front, sorted by error, point i with its own weight w_i spread from 0.9 to 0.1 along it,
  take one forward-mode gradient of the constraint-aware scalarisation through the rollout with the
  smooth saturation (`FrontBench._grad`), all points in one vmapped call:

      s_i = w_i z_err + (1 - w_i) z_peak + rho relu(peak - 1) / span_peak,   z = (f - ideal) / span,

  (ideal, span: the training front's corner and range), then one step of length r_k in u against the
  gradient, g_u = (d s / d log x) (log hi - log lo), u <- u - r_k g_u / |g_u|. The penalty rho moves
  points beyond the limits of eq. (3) into the feasible corner. The step is charged as many evaluations
  as its measured wall time buys at the sweep's measured seconds per evaluation; its new points are
  then evaluated as trials.

A round is taken while it fits in `budget` (a gradient step at its last measured price, with the
evaluation of its points); the last local round is cut to what is left, so a run without gradient
steps ends at `budget` evaluations, and one with them above it by at most one step and its points
(the first step's price is learnt by taking it).
"""

from __future__ import annotations

import time

import jax
import jax.numpy as jnp
import numpy as np

from fdc_jax.studies.compare_fronts import FrontBench, Trace, Clock, sobol_with_paper
from fdc_jax.studies.pareto import nondominated


def radii(r0: float, r1: float, rounds: int) -> np.ndarray:
    """The local radius of each planned round, geometric from r0 to r1, (rounds,)."""
    if rounds <= 1:
        return np.full(max(rounds, 0), float(r0))
    return r0 * (r1 / r0) ** (np.arange(rounds) / (rounds - 1))


def spread(idx: np.ndarray, key: np.ndarray, m: int) -> np.ndarray:
    """At most m of the indices idx, evenly spaced along `key` (both ends kept)."""
    idx = idx[np.argsort(key)]
    if len(idx) <= m:
        return idx
    return idx[np.unique(np.round(np.linspace(0, len(idx) - 1, m)).astype(int))]


def parents(F: np.ndarray, m: int, margin: float) -> np.ndarray:
    """Row indices of the parents of a local round (module docstring) among trials F (n, 2)."""
    ok = np.all(np.isfinite(F), axis=1)
    feas = np.flatnonzero(ok & (F[:, 1] <= 1.0 - margin))
    if len(feas):
        front = feas[nondominated(F[feas])]
        return spread(front, F[front, 0], m)
    fin = np.flatnonzero(ok)
    return fin[np.argsort(F[fin, 1])[:m]]


def local_children(u_par: np.ndarray, n: int, radius: float, rng: np.random.Generator) -> np.ndarray:
    """n children of the parents u_par (m, d): parent j mod m plus N(0, radius^2 I), clipped to the cube."""
    base = u_par[np.arange(n) % len(u_par)]
    return np.clip(base + radius * rng.standard_normal(base.shape), 0.0, 1.0)


def front_children(u_par: np.ndarray, n: int, radius: float, rng: np.random.Generator) -> np.ndarray:
    """n children along the parents u_par (m, d), sorted by error: half `local_children`, half drawn between
    neighbours, p_i + t (p_{i+1} - p_i) + N(0, (radius / 2)^2 I), t ~ U(0, 1), clipped to the cube (module
    docstring); all `local_children` when m < 2."""
    if len(u_par) < 2:
        return local_children(u_par, n, radius, rng)
    n_line = n // 2
    i = rng.integers(0, len(u_par) - 1, n_line)
    t = rng.uniform(size=(n_line, 1))
    line = u_par[i] + t * (u_par[i + 1] - u_par[i]) + 0.5 * radius * rng.standard_normal((n_line, u_par.shape[1]))
    return np.vstack([local_children(u_par, n - n_line, radius, rng), np.clip(line, 0.0, 1.0)])


OPERATORS = {"gauss": local_children, "front": front_children}  # a local round's children (module docstring)


def gradient_step(bench: FrontBench, u: np.ndarray, F: np.ndarray, radius: float, rho: float, trajs) -> np.ndarray:
    """One batched step of the penalised scalarisation (module docstring) from the front points u (m, 4)
    with training values F (m, 2), all m in one vmapped forward-mode call; returns the new points (m, 4)."""
    order = np.argsort(F[:, 0])
    u, F = u[order], F[order]
    w = np.linspace(0.9, 0.1, len(u)) if len(u) > 1 else np.array([0.5])
    ideal, span = F.min(0), np.maximum(np.ptp(F, axis=0), 1e-9)
    _, g = bench._grad(bench.theta(u), jnp.asarray(w), jnp.asarray(ideal), jnp.asarray(span), jnp.asarray(rho), trajs)
    g = np.stack([np.nan_to_num(np.asarray(g[k]), nan=0.0, posinf=0.0, neginf=0.0) for k in bench.names], axis=1)
    g_u = g * (bench.hi - bench.lo)
    norm = np.linalg.norm(g_u, axis=1, keepdims=True)
    return np.clip(u - radius * np.where(norm > 0, g_u / np.maximum(norm, 1e-300), 0.0), 0.0, 1.0)


def check_settings(budget: int, n_sweep: int, r0: float, r1: float, margin: float = 0.0, grad_every: int = 0,
                   rho: float = 10.0, batch: int = 0, operator: str = "gauss") -> None:
    """Raise one ValueError line unless the settings of `run_sweep_local` can run within `budget`."""
    if operator not in OPERATORS:
        raise ValueError(f"operator must be one of {', '.join(OPERATORS)}, got {operator!r}")
    if not (0 < n_sweep <= budget and 0 < r1 <= r0 and 0 <= margin < 1 and grad_every >= 0 and rho >= 0
            and batch >= 0 and not (grad_every and batch)):
        raise ValueError(f"need 0 < n_sweep <= budget, 0 < r1 <= r0, 0 <= margin < 1, grad_every >= 0, rho >= 0, "
                         f"batch >= 0 (0 with grad_every); got n_sweep={n_sweep}, budget={budget}, r0={r0}, "
                         f"r1={r1}, margin={margin}, grad_every={grad_every}, rho={rho}, batch={batch}")


def run_sweep_local(bench: FrontBench, trajs, budget: int, seed: int, n_sweep: int, r0: float, r1: float,
                    margin: float = 0.0, grad_every: int = 0, rho: float = 10.0, batch: int = 0,
                    operator: str = "gauss") -> Trace:
    """Our contestant (module docstring): n_sweep Sobol trials, then rounds of `batch` trials until `budget`.

    Args:
      bench: the problem.
      trajs: the training paths.
      budget: evaluations of the run.
      seed: the Sobol scramble and the local steps' draws.
      n_sweep: Sobol trials first (the paper's gains among them, first).
      r0, r1: the first and last local radius (unit cube).
      margin: parents are the front's points with peak <= 1 - margin.
      grad_every: every this many rounds one batched gradient step (0: none).
      rho: the penalty weight of the gradient's scalarisation.
      batch: trials per call (0: the bench's `batch`; another size needs no gradient step, whose program
        has the bench's shape).
      operator: how a local round draws its children, "gauss" or "front" (module docstring).
    """
    check_settings(budget, n_sweep, r0, r1, margin, grad_every, rho, batch, operator)
    clock, rng, B = Clock(), np.random.default_rng(seed), batch or bench.batch
    u = sobol_with_paper(bench, n_sweep, seed)
    for c in np.array_split(u, -(-n_sweep // B)):  # a batch at a time, each stamped when it ends
        clock.record(c, bench.objectives(c, trajs, B))
    per_eval = clock.rows[-1][3] / n_sweep  # measured seconds of one evaluation
    plan = radii(r0, r1, max(1, -(-(budget - n_sweep) // B)))
    k, cost = 0, 0.0
    while (left := int(budget - clock.evals + 1e-9)) > 0:
        U, F = (np.array(x) for x in zip(*[(r[0], r[1]) for r in clock.rows]))
        r = plan[min(k, len(plan) - 1)]
        k += 1
        if grad_every and k % grad_every == 0 and clock.evals + cost + min(B, left) <= budget:
            ok = np.flatnonzero(np.all(np.isfinite(F), axis=1))
            front = ok[nondominated(F[ok])]
            front = spread(front, F[front, 0], B)
            pad = np.concatenate([front, np.repeat(front[-1:], B - len(front))])  # one shape, one compile
            t = time.perf_counter()
            new = gradient_step(bench, U[pad], F[pad], r, rho, trajs)
            cost = (time.perf_counter() - t) / per_eval  # a step costs what its wall time buys
            clock.evals += cost
            new = np.unique(new, axis=0)  # the step's points, evaluated even where its price ran past budget
            clock.record(new, bench.objectives(new, trajs))
            continue
        kids = OPERATORS[operator](U[parents(F, B, margin)], min(B, left), r, rng)
        clock.record(kids, bench.objectives(kids, trajs, B))
    return clock.trace()
