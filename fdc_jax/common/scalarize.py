"""`scalarize(fn)`: `fn` evaluated entry by entry, so that every operation it traces is a scalar one.

A function written for one example (a 6 x 6 mass matrix, a 6-vector of errors) traces array operations:
dots, slices, concatenates, reductions. Batched with `jax.vmap`, each becomes a batched operation, and
on a GPU XLA gives most of them their own kernel, writing the intermediates of every batch member to
memory between kernels. `scalarize` re-traces `fn` from its jaxpr with every array of static shape held
as a numpy object array of 0-d values: an (n, n) matmul becomes n^3 scalar multiplies and adds, a slice
or a transpose only moves entries, and constants (a model's fixed geometry, `jnp.eye`) are folded while
tracing. Under `vmap` every operation left is elementwise over the batch, which XLA fuses into a few
kernels that keep a member's state in registers (benchmarks/RESULTS.md, "The rolled-out FDC step").

The values are those of `fn` up to the order of floating-point sums. What it does not handle:

- derivatives: `custom_jvp` / `custom_vjp` functions are evaluated through their primal, so use the
  scalarised function forward only (sweeps), not under `jax.grad`;
- control flow other than `cond` (both branches are evaluated and selected) and `dynamic_slice` with
  traced starts (a select over the possible starts): a `scan`, `while` or a gather at traced indices
  raises `NotImplementedError` naming the primitive;
- large arrays: the traced program grows with the number of entries (use it for n <= ~10 matrices).
"""

from __future__ import annotations

import itertools

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax
from jax.extend import core as jcore

__all__ = ["scalarize"]

_ELEMENTWISE = frozenset({
    "abs", "acos", "add", "and", "asin", "atan", "atan2", "cbrt", "ceil", "clamp", "convert_element_type", "copy",
    "cos", "div", "eq", "erf", "exp", "exp2", "expm1", "floor", "ge", "gt", "integer_pow", "is_finite", "le",
    "log", "log1p", "logistic", "lt", "max", "min", "mul", "ne", "neg", "nextafter", "not", "or", "pow",
    "reduce_precision", "rem", "round", "rsqrt", "select_n", "sign", "sin", "sqrt", "square", "stop_gradient",
    "sub", "tan", "tanh", "xor"})
_CALLS = frozenset({"jit", "pjit", "closed_call", "core_call", "remat", "checkpoint", "custom_jvp_call",
                    "custom_vjp_call", "custom_vjp_call_jaxpr"})
_REDUCE = {"reduce_sum": lax.add_p, "reduce_max": lax.max_p, "reduce_min": lax.min_p, "reduce_or": lax.or_p,
           "reduce_and": lax.and_p}


def _constant(x) -> bool:
    return isinstance(x, (np.generic, np.ndarray, int, float, bool))


def _empty(shape) -> np.ndarray:
    return np.empty(shape, dtype=object)


def _entries(x, shape=None) -> np.ndarray:
    """An array (constant or traced) as an object array of its 0-d entries; a scalar filled into `shape`."""
    if shape is not None:
        out = _empty(shape)
        for idx in np.ndindex(*shape):
            out[idx] = x
        return out
    out = _empty(np.shape(x))
    for idx in np.ndindex(*np.shape(x)):
        out[idx] = x[idx] if np.ndim(x) else x
    return out


def _bind(prim, args, params):
    """`prim` on 0-d entries: folded to a numpy scalar when every argument is a constant."""
    if all(_constant(a) for a in args):
        with jax.ensure_compile_time_eval():
            return np.asarray(prim.bind(*args, **params))[()]
    return prim.bind(*args, **params)


def _zero(x) -> bool:
    return _constant(x) and x == 0


def _map(prim, vals, params, shape):
    vals = [np.broadcast_to(v, shape) for v in vals]
    out = _empty(shape)
    for idx in np.ndindex(*shape):
        out[idx] = _bind(prim, [v[idx] for v in vals], params)
    return out


def _fold(prim, items):
    acc = items[0]
    for t in items[1:]:
        acc = _bind(prim, [acc, t], {})
    return acc


def _dot_general(lhs, rhs, params, dtype):
    """Sums of products, left to right, skipping products with a constant zero (structural zeros)."""
    (lc, rc), (lb, rb) = params["dimension_numbers"]
    lf = [d for d in range(lhs.ndim) if d not in lc and d not in lb]
    rf = [d for d in range(rhs.ndim) if d not in rc and d not in rb]
    L, R = np.transpose(lhs, [*lb, *lf, *lc]), np.transpose(rhs, [*rb, *rf, *rc])
    nb, nl, nr = len(lb), len(lf), len(rf)
    out = _empty(L.shape[:nb + nl] + R.shape[nb:nb + nr])
    for idx in np.ndindex(*out.shape):
        a, b = L[idx[:nb + nl]], R[idx[:nb] + idx[nb + nl:]]
        terms = [_bind(lax.mul_p, [x, y], {}) for x, y in zip(a.reshape(-1), b.reshape(-1))
                 if not (_zero(x) or _zero(y))]
        out[idx] = _fold(lax.add_p, terms) if terms else np.zeros((), dtype)[()]
    return out


def _reduce(x, axes, prim):
    rest = [d for d in range(x.ndim) if d not in axes]
    xt = np.transpose(x, rest + list(axes))
    out = _empty(xt.shape[:len(rest)])
    for idx in np.ndindex(*out.shape):
        out[idx] = _fold(prim, list(xt[idx].reshape(-1)))
    return out


def _argmax(x, axis, index_dtype):
    """The first index of the maximum along `axis`, by compares and selects."""
    xt = np.moveaxis(x, axis, -1)
    out = _empty(xt.shape[:-1])
    for idx in np.ndindex(*out.shape):
        best, arg = xt[idx][0], np.zeros((), index_dtype)[()]
        for i, t in enumerate(xt[idx][1:], 1):
            better = _bind(lax.gt_p, [t, best], {})
            best = _bind(lax.select_n_p, [better, best, t], {})
            arg = _bind(lax.select_n_p, [better, arg, np.asarray(i, index_dtype)[()]], {})
        out[idx] = arg
    return out


def _pad(x, value, config):
    for d, (lo, hi, interior) in enumerate(config):
        if interior:
            raise NotImplementedError("scalarize: pad with interior padding")
        n = x.shape[d]
        y = _entries(value, x.shape[:d] + (n + lo + hi,) + x.shape[d + 1:])
        a, b = max(0, -lo), n - max(0, -hi)
        src, dst = [slice(None)] * x.ndim, [slice(None)] * x.ndim
        src[d], dst[d] = slice(a, b), slice(max(0, lo), max(0, lo) + b - a)
        y[tuple(dst)] = x[tuple(src)]
        x = y
    return x


def _dynamic_slice(x, starts, sizes):
    """Constant starts: a slice (clamped as lax does). Traced starts: a select over every start."""
    if all(_constant(s) for s in starts):
        st = [int(np.clip(s, 0, n - k)) for s, n, k in zip(starts, x.shape, sizes)]
        return x[tuple(slice(a, a + k) for a, k in zip(st, sizes))]
    out = None
    for combo in itertools.product(*[range(n - k + 1) for n, k in zip(x.shape, sizes)]):
        piece = x[tuple(slice(a, a + k) for a, k in zip(combo, sizes))]
        hit = True
        for s, a, n, k in zip(starts, combo, x.shape, sizes):
            if n > k:
                dt = np.asarray(s).dtype if _constant(s) else s.dtype
                s = _bind(lax.clamp_p, [np.zeros((), dt)[()], s, np.asarray(n - k, dt)[()]], {})
                h = _bind(lax.eq_p, [s, np.asarray(a, dt)[()]], {})
                hit = h if hit is True else _bind(lax.and_p, [hit, h], {})
        out = piece if out is None else _map(lax.select_n_p, [_entries(hit, piece.shape), out, piece], {},
                                             piece.shape)
    return out


def _gather(eqn, x, indices):
    """A gather at constant indices: the same gather run on the entries' positions says which moves where."""
    if not all(_constant(i) for i in indices.reshape(-1)):
        raise NotImplementedError("scalarize: gather at traced indices")
    pos = np.arange(1, x.size + 1).reshape(x.shape)  # 1-based: 0 marks a filled entry
    idx = np.asarray(indices.tolist(), dtype=eqn.invars[1].aval.dtype)
    with jax.ensure_compile_time_eval():
        moved = np.asarray(eqn.primitive.bind(jnp.asarray(pos), jnp.asarray(idx), **{**eqn.params, "fill_value": 0}))
    fill = np.asarray(eqn.params.get("fill_value") or 0, eqn.outvars[0].aval.dtype)[()]
    flat, out = x.reshape(-1), _empty(moved.shape)
    for i in np.ndindex(*moved.shape):
        out[i] = flat[moved[i] - 1] if moved[i] else fill
    return out


def _cond(p, index, ops):
    """A constant index (a `platform_dependent` choice): that branch. A traced one: every branch, selected."""
    branches = p["branches"]
    if _constant(index):
        return _closed(branches[int(np.clip(index, 0, len(branches) - 1))], ops)
    outs = [_closed(b, ops) for b in branches]
    i = _bind(lax.convert_element_type_p, [index], dict(new_dtype=np.dtype(np.int32), weak_type=False, sharding=None))
    i = _bind(lax.clamp_p, [np.int32(0), i, np.int32(len(branches) - 1)], {})
    return [_map(lax.select_n_p, [_entries(i, os[0].shape), *os], {}, os[0].shape) for os in zip(*outs)]


def _eqn(eqn, vals):
    """One equation of a jaxpr on object arrays: its outputs, a list of object arrays."""
    name, p = eqn.primitive.name, eqn.params
    shape = eqn.outvars[0].aval.shape if eqn.outvars else ()
    x = vals[0] if vals else None
    if name in _ELEMENTWISE:
        return [_map(eqn.primitive, vals, p, shape)]
    if name in _CALLS:
        j = p.get("jaxpr") or p.get("call_jaxpr") or p.get("fun_jaxpr")
        return _closed(j, vals) if hasattr(j, "consts") else _eval(j, [], vals)
    if name in _REDUCE:
        return [_reduce(x, p["axes"], _REDUCE[name])]
    if name == "broadcast_in_dim":
        bd = p["broadcast_dimensions"]
        return [np.broadcast_to(x.reshape([x.shape[bd.index(d)] if d in bd else 1 for d in range(len(shape))]), shape)]
    if name == "reshape":
        return [x.reshape(p["new_sizes"])]
    if name == "squeeze":
        return [np.squeeze(x, axis=tuple(p["dimensions"]))]
    if name == "expand_dims":
        return [np.expand_dims(x, tuple(p["dimensions"]))]
    if name == "slice":
        strides = p["strides"] or (1,) * x.ndim
        return [x[tuple(slice(a, b, s) for a, b, s in zip(p["start_indices"], p["limit_indices"], strides))]]
    if name == "concatenate":
        return [np.concatenate(vals, axis=p["dimension"])]
    if name == "stack":
        return [np.stack(vals, axis=p["axis"])]
    if name == "transpose":
        return [np.transpose(x, p["permutation"])]
    if name == "pad":
        return [_pad(x, vals[1][()], p["padding_config"])]
    if name == "dot_general":
        return [_dot_general(vals[0], vals[1], p, eqn.outvars[0].aval.dtype)]
    if name == "argmax":
        return [_argmax(x, p["axes"][0], p["index_dtype"])]
    if name == "iota":
        d = p["dimension"]
        ramp = np.arange(shape[d], dtype=p["dtype"]).reshape([-1 if i == d else 1 for i in range(len(shape))])
        return [_entries(np.broadcast_to(ramp, shape))]
    if name == "platform_index":  # the default branch of `lax.platform_dependent`
        plats = p["platforms"]
        default = next((i for i, names in enumerate(plats) if not names), len(plats))
        return [_entries(np.asarray(default, eqn.outvars[0].aval.dtype))]
    if name == "cond":
        return _cond(p, vals[0][()], vals[1:])
    if name == "dynamic_slice":
        return [_dynamic_slice(x, [s[()] for s in vals[1:]], p["slice_sizes"])]
    if name == "gather":
        return [_gather(eqn, x, vals[1])]
    raise NotImplementedError(f"scalarize: primitive '{name}' is not supported")


def _literal(v) -> np.ndarray:
    return _entries(np.asarray(v.val, dtype=v.aval.dtype))


def _eval(jaxpr, consts, args):
    env = dict(zip(jaxpr.constvars, consts)) | dict(zip(jaxpr.invars, args))
    read = lambda v: _literal(v) if isinstance(v, jcore.Literal) else env[v]  # noqa: E731
    for eqn in jaxpr.eqns:
        env.update(zip(eqn.outvars, _eqn(eqn, [read(v) for v in eqn.invars])))
    return [read(v) for v in jaxpr.outvars]


def _closed(closed, vals):
    consts = [_entries(c) if isinstance(c, jax.core.Tracer) else _entries(np.asarray(c)) for c in closed.consts]
    return _eval(closed.jaxpr, consts, vals)


def scalarize(fn):
    """`fn`, same signature and values, traced as scalar operations on the entries of its arrays.

    The outputs pass through one `lax.optimization_barrier`, so the scalar program ends where `fn` does.
    Forward use only (module docstring).
    """
    def scalar_fn(*args):
        closed, out_shape = jax.make_jaxpr(fn, return_shape=True)(*args)
        outs = [o.copy() for o in _closed(closed, [_entries(a) for a in jax.tree_util.tree_leaves(args)])]
        slots = [(o, idx) for o in outs for idx in np.ndindex(*o.shape) if not _constant(o[idx])]
        if slots:
            for (o, idx), held in zip(slots, lax.optimization_barrier([o[idx] for o, idx in slots])):
                o[idx] = held
        leaves = []
        for o, aval in zip(outs, jax.tree_util.tree_leaves(out_shape)):
            flat = [jnp.asarray(e, aval.dtype) for e in o.reshape(-1)]
            leaves.append(jnp.stack(flat).reshape(aval.shape) if aval.shape else flat[0])
        return jax.tree_util.tree_unflatten(jax.tree_util.tree_structure(out_shape), leaves)
    return scalar_fn
