"""A trial, measured and not kept: `minor_vmap`, `jax.vmap` with the batch as the last axis.

    python benchmarks/minor_vmap_trial.py [--variant nominal nric] [--dtype float64 float32]
        [--batch 1024] [--steps 500] [--unroll 16 [--fold-reductions]] [--profile DIR]

Issue 12's path to 1 M steps/s was "make the batch the innermost, vectorised axis". `jax.vmap` puts
the batch first (`lax.scan` moves a batched carry's axis to the front, `concatenate` and
`dot_general` theirs too), and a profile of the vmapped nominal step (batch 1024, float64) spends
about 40 % of its time in copies and concatenations (`--profile`). `minor_vmap(fn)` below tests the layout
without rewriting the library: it evaluates the single-example jaxpr of `fn` with a trailing batch
axis on every value that depends on the batch (entry (i, j) of a batched (6, 6, B) matrix is then
a contiguous (B,) vector), unbatched values stay unbatched, `dot_general` becomes a broadcast
multiply and a sum over the contracting axes (ordered so that no operand is transposed), and any
primitive without a rule falls back to `jax.vmap` of that one primitive. Its results agree with
`jax.vmap` to rounding (9.5e-11 relative at most in the metrics of the FDC rollout, float64).

This script times the same FDC rollout (`bench_rollout.py`'s circle, JD+CFS, gains batched over
f_cut) both ways in one process and prints the ratio. On the 2-core development CPU it was
slower in every case (benchmarks/RESULTS.md), so the library keeps `jax.vmap`. Summing short
contractions as slices instead (`--unroll 16`) was slower still, about 6x, and reductions too
(`--fold-reductions`) about 10x.

It is a forward transformation: `custom_jvp` / `custom_vjp` functions and checkpoints are
evaluated through their primal programs.
"""

from __future__ import annotations

import functools
from typing import Any, Callable

import jax
import jax.extend.core as jcore
import numpy as np
from jax import lax

_ELEMENTWISE = frozenset("""
    abs acos acosh add and asin asinh atan atan2 atanh cbrt ceil clamp conj convert_element_type copy
    copy_p cos cosh digamma div eq erf erf_inv erfc exp exp2 expm1 floor ge gt imag integer_pow
    is_finite le lgamma log log1p logistic lt max min mul ne neg nextafter not or population_count pow
    real reduce_precision rem round rsqrt select_n shift_left shift_right_arithmetic
    shift_right_logical sign sin sinh sqrt square sub tan tanh xor
""".split())
UNROLL_MAX = 0  # contractions of up to this many terms summed as slices (--unroll; 0: none)
FOLD_REDUCTIONS = False  # short reductions summed as slices too (--fold-reductions)
_REDUCTIONS = frozenset("reduce_sum reduce_max reduce_min reduce_prod reduce_and reduce_or argmax argmin".split())
_FOLDS = {"reduce_sum": lax.add, "reduce_max": lax.max, "reduce_min": lax.min, "reduce_prod": lax.mul,
          "reduce_and": lax.bitwise_and, "reduce_or": lax.bitwise_or}
_INLINE = {"jit": "jaxpr", "pjit": "jaxpr", "custom_jvp_call": "call_jaxpr", "custom_vjp_call": "call_jaxpr",
           "remat2": "jaxpr", "checkpoint": "jaxpr", "closed_call": "call_jaxpr", "core_call": "call_jaxpr"}


def minor_vmap(fn: Callable, in_axes: Any = 0) -> Callable:
    """`fn` mapped over a leading batch axis like `jax.vmap(fn, in_axes)`, evaluated batch-last.

    Args:
      fn: a function of arrays (pytrees) for one example; traceable by `jax.make_jaxpr`.
      in_axes: 0 or None per argument (a pytree prefix of the arguments, as for `jax.vmap`): 0
        marks arguments batched along their leading axis, None arguments shared by the batch.

    Returns:
      A function of the batched arguments whose outputs have the batch as their leading axis,
      as `jax.vmap(fn, in_axes)` returns them.

    Raises:
      ValueError: if no argument is batched, an axis other than 0 or None is given, or the
        batched arguments disagree on the batch size.
    """
    @functools.wraps(fn)
    def mapped(*args):
        leaves, tree = jax.tree_util.tree_flatten(args)
        axes = _flat_axes(in_axes, args, tree)
        sizes = {np.shape(x)[0] for x, a in zip(leaves, axes) if a == 0}
        if not sizes:
            raise ValueError("minor_vmap: no argument is batched (every in_axes entry is None)")
        if len(sizes) > 1:
            raise ValueError(f"minor_vmap: the batched arguments have different batch sizes {sorted(sizes)}")
        B = sizes.pop()
        example = [jax.ShapeDtypeStruct(np.shape(x)[1:] if a == 0 else np.shape(x), jax.numpy.result_type(x))
                   for x, a in zip(leaves, axes)]
        closed, out_shape = jax.make_jaxpr(lambda *f: fn(*jax.tree_util.tree_unflatten(tree, f)),
                                           return_shape=True)(*example)
        vals = [jax.numpy.moveaxis(jax.numpy.asarray(x), 0, -1) if a == 0 else x for x, a in zip(leaves, axes)]
        outs, flags = _eval(closed.jaxpr, closed.consts, vals, [a == 0 for a in axes], B)
        outs = [jax.numpy.moveaxis(o, -1, 0) if f else jax.numpy.broadcast_to(o, (B,) + np.shape(o))
                for o, f in zip(outs, flags)]
        return jax.tree_util.tree_unflatten(jax.tree_util.tree_structure(out_shape), outs)

    return mapped


def _flat_axes(in_axes, args, tree) -> list:
    if in_axes in (0, None):
        axes = [in_axes] * tree.num_leaves
    else:
        if not isinstance(in_axes, (tuple, list)) or len(in_axes) != len(args):
            raise ValueError("minor_vmap: in_axes must be 0, None, or one entry per argument")
        axes = []
        for a, x in zip(in_axes, args):
            n = len(jax.tree_util.tree_leaves(x))
            sub = jax.tree_util.tree_leaves(a, is_leaf=lambda v: v is None)
            if a in (0, None):
                axes += [a] * n
            elif len(sub) == n:
                axes += sub
            else:
                raise ValueError("minor_vmap: an in_axes entry must be 0, None, or match its argument's leaves")
    bad = {a for a in axes if a not in (0, None)}
    if bad:
        raise ValueError(f"minor_vmap: in_axes entries must be 0 or None, got {sorted(map(str, bad))}")
    return axes


def _bcast(x, B: int):
    """An unbatched value with the trailing batch axis."""
    x = jax.numpy.asarray(x)
    return lax.broadcast_in_dim(x, x.shape + (B,), tuple(range(x.ndim)))


def _to_shape(x, batched: bool, shape: tuple, B: int):
    """x (example shape (), `shape`, or `shape` with some sizes 1) as an array of shape `shape` + (B,)."""
    x = jax.numpy.asarray(x)
    ex = x.shape[:-1] if batched else x.shape
    if batched and ex == shape:
        return x
    dims = tuple(range(len(shape))) if len(ex) == len(shape) else ()  # equal rank: size-1 dims stretch
    if batched:
        dims = dims + (len(shape),)
    return lax.broadcast_in_dim(x, shape + (B,), dims)


def _eval(jaxpr, consts, args, flags, B: int):
    """(outputs, batched flags) of `jaxpr` with the batched values carrying a trailing axis."""
    env = {}

    def read(v):
        return (v.val, False) if isinstance(v, jcore.Literal) else env[v]

    for v, c in zip(jaxpr.constvars, consts):
        env[v] = (c, False)
    for v, a, f in zip(jaxpr.invars, args, flags):
        env[v] = (a, f)
    for eqn in jaxpr.eqns:
        ins = [read(v) for v in eqn.invars]
        vals, fl = [x for x, _ in ins], [f for _, f in ins]
        if not any(fl):
            out = eqn.primitive.bind(*vals, **eqn.primitive.get_bind_params(eqn.params))
            outs = list(out) if eqn.primitive.multiple_results else [out]
            ofl = [False] * len(outs)
        else:
            outs, ofl = _rule(eqn, vals, fl, B)
        for v, o, f in zip(eqn.outvars, outs, ofl):
            env[v] = (o, f)
    res = [read(v) for v in jaxpr.outvars]
    return [x for x, _ in res], [f for _, f in res]


def _rule(eqn, vals, fl, B):
    name, p = eqn.primitive.name, eqn.params
    if name in _ELEMENTWISE:
        shape = tuple(eqn.outvars[0].aval.shape)
        ops = [_to_shape(x, f, shape, B) for x, f in zip(vals, fl)]
        return [eqn.primitive.bind(*ops, **p)], [True]
    if name in _INLINE:
        inner = p[_INLINE[name]]
        jaxpr, consts = (inner.jaxpr, inner.consts) if hasattr(inner, "consts") else (inner, [])
        if name == "custom_vjp_call" and len(vals) != len(jaxpr.invars):
            return _fallback(eqn, vals, fl)
        return _eval(jaxpr, consts, vals, fl, B)
    if name == "scan":
        return _scan(p, vals, fl, B)
    if name == "cond":
        return _cond(p, vals, fl, B)
    x = vals[0]
    nd = eqn.invars[0].aval.ndim
    if name == "broadcast_in_dim" and fl[0] and len(vals) == 1:
        shape = tuple(p["shape"]) + (B,)
        return [lax.broadcast_in_dim(x, shape, tuple(p["broadcast_dimensions"]) + (len(p["shape"]),))], [True]
    if name == "reshape" and fl[0] and p.get("dimensions") is None and len(vals) == 1:
        return [lax.reshape(x, tuple(p["new_sizes"]) + (B,))], [True]
    if name == "squeeze":
        return [lax.squeeze(x, tuple(d % nd for d in p["dimensions"]))], [True]
    if name == "slice":
        strides = None if p["strides"] is None else tuple(p["strides"]) + (1,)
        return [lax.slice(x, tuple(p["start_indices"]) + (0,), tuple(p["limit_indices"]) + (B,), strides)], [True]
    if name == "transpose":
        return [lax.transpose(x, tuple(p["permutation"]) + (nd,))], [True]
    if name in _FOLDS and FOLD_REDUCTIONS and 0 < int(np.prod([eqn.invars[0].aval.shape[a] for a in p["axes"]])) <= UNROLL_MAX:
        for a in sorted(p["axes"], reverse=True):  # a short reduction as elementwise folds, fused
            x = functools.reduce(_FOLDS[name], [lax.index_in_dim(x, i, a, keepdims=False) for i in range(x.shape[a])])
        return [x], [True]
    if name in _REDUCTIONS:
        return [eqn.primitive.bind(x, **p)], [True]
    if name in ("cumsum", "cumprod", "cummax", "cummin", "cumlogsumexp"):
        return [eqn.primitive.bind(x, **p)], [True]
    if name in ("concatenate", "stack"):
        shapes = [tuple(v.aval.shape) for v in eqn.invars]
        ops = [_to_shape(v, f, s, B) for v, f, s in zip(vals, fl, shapes)]
        return [eqn.primitive.bind(*ops, **p)], [True]
    if name == "split":
        return list(eqn.primitive.bind(x, **p)), [True] * len(eqn.outvars)
    if name == "pad" and fl[0] and not fl[1]:
        return [lax.pad(x, vals[1], tuple(p["padding_config"]) + ((0, 0, 0),))], [True]
    if name == "dynamic_slice" and fl[0] and not any(fl[1:]):
        zero = np.zeros((), np.asarray(vals[1]).dtype) if len(vals) > 1 else np.int32(0)
        return [lax.dynamic_slice(x, list(vals[1:]) + [zero], tuple(p["slice_sizes"]) + (B,))], [True]
    if name == "dot_general":
        return [_dot_general(eqn, vals, fl)], [True]
    return _fallback(eqn, vals, fl)


def _fallback(eqn, vals, fl):
    """`jax.vmap` of the one primitive over the trailing axis (the batch-first path, correct for any)."""
    params = eqn.primitive.get_bind_params(eqn.params)
    out = jax.vmap(lambda *a: eqn.primitive.bind(*a, **params),
                   in_axes=[-1 if f else None for f in fl], out_axes=-1)(*vals)
    outs = list(out) if eqn.primitive.multiple_results else [out]
    return outs, [True] * len(outs)


def _dot_general(eqn, vals, fl):
    """dot_general as a broadcast multiply and a sum over the contracting axes, batch kept last.

    The product is formed in one index space that lists every label (batch, free and contracting
    dimensions) in an order consistent with both operands and the output, found by a topological
    sort, so neither operand is transposed; only where no such order exists are they transposed.
    """
    (lc, rc), (lb, rb) = eqn.params["dimension_numbers"]
    la, ra = eqn.invars[0].aval, eqn.invars[1].aval
    dtype = eqn.outvars[0].aval.dtype
    lf = [d for d in range(la.ndim) if d not in lc and d not in lb]
    rf = [d for d in range(ra.ndim) if d not in rc and d not in rb]
    # labels: ("b", i) batch pair i, ("c", i) contracting pair i, ("l", d) / ("r", d) free dims
    lab_l = {d: ("b", i) for i, d in enumerate(lb)} | {d: ("c", i) for i, d in enumerate(lc)} | {d: ("l", d) for d in lf}
    lab_r = {d: ("b", i) for i, d in enumerate(rb)} | {d: ("c", i) for i, d in enumerate(rc)} | {d: ("r", d) for d in rf}
    out = [("b", i) for i in range(len(lb))] + [("l", d) for d in lf] + [("r", d) for d in rf]
    chains = [[lab_l[d] for d in range(la.ndim)], [lab_r[d] for d in range(ra.ndim)], out]
    order = _merge_orders(chains)
    size = {lab_l[d]: la.shape[d] for d in range(la.ndim)} | {lab_r[d]: ra.shape[d] for d in range(ra.ndim)}
    if order is None:  # no common order: transpose both into [batch, lhs free, rhs free, contracting]
        order = out + [("c", i) for i in range(len(lc))]
    shape = tuple(size[k] for k in order)
    B = None

    def place(x, batched, labels):
        nonlocal B
        x = jax.numpy.asarray(x).astype(dtype)
        pos = [order.index(k) for k in labels]
        perm = sorted(range(len(pos)), key=lambda i: pos[i])
        if perm != list(range(len(pos))):
            x = lax.transpose(x, tuple(perm) + ((len(pos),) if batched else ()))
        pos = sorted(pos)
        if batched:
            B = x.shape[-1]
        return x, tuple(pos), batched

    ops = [place(vals[0], fl[0], chains[0][:]), place(vals[1], fl[1], chains[1][:])]
    full = shape + (B,)
    L, R = (lax.broadcast_in_dim(x, full, pos + ((len(shape),) if b else ())) for x, pos, b in ops)
    axes = [i for i, k in enumerate(order) if k[0] == "c"]
    prod = L * R
    if not 0 < int(np.prod([shape[a] for a in axes])) <= UNROLL_MAX:
        return jax.numpy.sum(prod, axis=tuple(axes))
    for a in reversed(axes):  # a short sum of slices: elementwise adds that XLA fuses, no reduction
        parts = [lax.index_in_dim(prod, i, a, keepdims=False) for i in range(prod.shape[a])]
        prod = functools.reduce(lax.add, parts)
    return prod


def _merge_orders(chains):
    """A list of all labels in which each chain's labels keep their order, or None if there is none."""
    nodes = list(dict.fromkeys(k for c in chains for k in c))
    after = {k: set() for k in nodes}
    for c in chains:
        for a, b in zip(c, c[1:]):
            after[a].add(b)
    indeg = {k: 0 for k in nodes}
    for a in nodes:
        for b in after[a]:
            indeg[b] += 1
    ready = [k for k in nodes if indeg[k] == 0]
    order = []
    while ready:
        k = ready.pop(0)
        order.append(k)
        for b in sorted(after[k], key=nodes.index):
            indeg[b] -= 1
            if indeg[b] == 0:
                ready.append(b)
    return order if len(order) == len(nodes) else None


def _scan(p, vals, fl, B):
    """lax.scan with every carry and output batched (the batch-last body inside)."""
    nc, nk = p["num_consts"], p["num_carry"]
    body = p["jaxpr"]
    consts, init, xs = vals[:nc], vals[nc:nc + nk], vals[nc + nk:]
    cfl, ifl, xfl = fl[:nc], fl[nc:nc + nk], fl[nc + nk:]
    init = [x if f else _bcast(x, B) for x, f in zip(init, ifl)]

    def step(carry, x):
        outs, ofl = _eval(body.jaxpr, body.consts, list(consts) + list(carry) + list(x),
                          list(cfl) + [True] * nk + list(xfl), B)
        outs = [o if f else _bcast(o, B) for o, f in zip(outs, ofl)]
        return outs[:nk], outs[nk:]

    carry, ys = lax.scan(step, init, xs, length=p["length"], reverse=p["reverse"], unroll=p["unroll"])
    return list(carry) + list(ys), [True] * (len(carry) + len(ys))


def _cond(p, vals, fl, B):
    """lax.cond/switch: a shared index picks one branch; a batched one evaluates all and selects."""
    branches = p["branches"]
    idx, ops, ofl = vals[0], vals[1:], fl[1:]

    def run(br, *a):
        outs, f = _eval(br.jaxpr, br.consts, list(a), list(ofl), B)
        return [o if g else _bcast(o, B) for o, g in zip(outs, f)]

    if not fl[0]:
        outs = lax.switch(idx, [functools.partial(run, br) for br in branches], *ops)
        return list(outs), [True] * len(outs)
    results = [run(br, *ops) for br in branches]
    outs = []
    for k in range(len(results[0])):
        cases = [r[k] for r in results]
        pred = _to_shape(idx, True, tuple(cases[0].shape[:-1]), B)
        outs.append(lax.select_n(pred, *cases))
    return outs, [True] * len(outs)


def main(argv=None) -> None:
    import argparse
    import sys
    import time
    from pathlib import Path

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--variant", nargs="+", default=["nominal", "nric"])
    ap.add_argument("--dtype", nargs="+", default=["float64", "float32"])
    ap.add_argument("--batch", type=int, nargs="+", default=[1024])
    ap.add_argument("--steps", type=int, default=500)
    ap.add_argument("--profile", help="also trace one run of each with jax.profiler into DIR and print the "
                    "shares of op time: copies and concatenations, YNNPACK fusions, dots, the largest kinds")
    ap.add_argument("--unroll", type=int, default=0, help="sum contractions of up to N terms as slices")
    ap.add_argument("--fold-reductions", action="store_true", help="sum short reductions as slices too")
    a = ap.parse_args(argv)
    global UNROLL_MAX, FOLD_REDUCTIONS
    UNROLL_MAX, FOLD_REDUCTIONS = a.unroll, a.fold_reductions
    jax.config.update("jax_enable_x64", "float64" in a.dtype)
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    import bench_rollout as br
    from _common import machine
    from fdc_jax.control.config import mode
    from fdc_jax.control.gains import paper
    from fdc_jax.control.limits import paper_limits
    from fdc_jax.model.robot import REAL_MODEL, load_robot
    from fdc_jax.sim.rollout import simulate

    print(machine(), flush=True)
    print(f"{'variant':8s} {'dtype':8s} {'batch':>6s} {'vmap steps/s':>13s} {'minor steps/s':>14s} {'ratio':>6s} "
          f"{'max rel diff':>12s}", flush=True)
    for dtype in a.dtype:
        dt_ = jax.numpy.dtype(dtype)
        nom, real = load_robot(dtype=dt_), load_robot(REAL_MODEL, dtype=dt_)
        lim = jax.tree_util.tree_map(lambda x: x.astype(dt_), paper_limits())
        traj = br.circle(nom, a.steps)
        for variant in a.variant:
            cfg = mode("JD+CFS", nric=(variant == "nric"), backend="chain")
            for B in a.batch:
                gb = br.batch_gains(paper(), B, dt_)
                one = functools.partial(lambda g, cfg: simulate(nom, g, traj, cfg, lim, real=real, decimation=100)[0],
                                        cfg=cfg)
                rates, outs = [], []
                for mapper in (jax.vmap, minor_vmap):
                    f = jax.jit(mapper(one)).lower(gb).compile()
                    outs.append(jax.block_until_ready(f(gb)))
                    ts = []
                    for _ in range(3):
                        t = time.perf_counter()
                        jax.block_until_ready(f(gb))
                        ts.append(time.perf_counter() - t)
                    rates.append(B * a.steps / float(np.median(ts)))
                    if a.profile:
                        shares = _op_shares(f, gb, Path(a.profile) / f"{variant}_{dtype}_{B}_{mapper.__name__}")
                        groups = {g: sum(v for k, v in shares if any(w in k for w in words)) for g, words in
                                  (("copies", ("concatenate", "copy", "transpose")), ("ynnpack", ("ynn",)),
                                   ("dots", ("dot",)))}
                        print(f"  {mapper.__name__}: " + ", ".join(f"{g} {v:.0%}" for g, v in groups.items())
                              + "; largest: " + ", ".join(f"{k} {v:.0%}" for k, v in shares[:4]), flush=True)
                diff = max(float(np.max(np.abs(np.asarray(x, float) - np.asarray(y, float))
                                        / (1e-300 + np.abs(np.asarray(x, float)) + np.abs(np.asarray(y, float)))))
                           for x, y in zip(jax.tree_util.tree_leaves(outs[0]), jax.tree_util.tree_leaves(outs[1])))
                print(f"{variant:8s} {dtype:8s} {B:6d} {rates[0]:13,.0f} {rates[1]:14,.0f} {rates[1] / rates[0]:6.2f} "
                      f"{diff:12.1e}", flush=True)


def _op_shares(compiled, args, out_dir):
    """[(op kind, share of the traced op time)], largest first: one traced call of `compiled`.

    The kind is the XLA op name without its numeric suffix (e.g. "ynn_fusion", "dot_general");
    the executor's and Python's own spans are left out.
    """
    import collections
    import gzip
    import json
    import re

    with jax.profiler.trace(str(out_dir)):
        jax.block_until_ready(compiled(args))
    trace = max(out_dir.rglob("*.trace.json.gz"), key=lambda q: q.stat().st_mtime)
    total = collections.Counter()
    for e in json.load(gzip.open(trace))["traceEvents"]:
        if e.get("ph") == "X" and not e["name"].startswith(("ThunkExecutor", "$", "while", "call")):
            total[re.sub(r"\.\d+$", "", e["name"])] += e["dur"]
    n = sum(total.values())
    return [(k, v / n) for k, v in total.most_common()]


if __name__ == "__main__":
    main()
