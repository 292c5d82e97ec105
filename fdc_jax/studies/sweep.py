"""Batched, sharded, resumable gain sweeps: design x trajectories x model variants -> Parquet.

`run_sweep(config, out_dir)` runs every row (one gain set on one trajectory with one model
variant) through `fdc_jax.sim.rollout.simulate`, vmapped over a batch of rows and sharded over all
local devices along the batch axis (a 1-D `Mesh` named "batch"). Every batch has the same padded
shape, so the program is compiled once (ahead of time) and reused.

Output folder::

    manifest.json              the plan (config, hash, rows, batches) and, at the end, timings
    parts/part-000042.parquet  rows of batch 42, written atomically (temp file, fsync, os.replace)
    results.parquet            all rows sorted by row_id, assembled from the parts at the end

A batch is done exactly when its part file exists and reads back with the expected rows, so a run
killed at any moment and resumed with `resume=True` recomputes only the missing batches and ends
with the rows of an uninterrupted run; so does a distributed run whose peer died (the survivor raises
`PeerLost`), resumed on any number of processes. Diverged rows are kept and flagged (`diverged`);
`summarize` leaves them out of every aggregate and counts them.
"""

from __future__ import annotations

import datetime
import functools
import time
from pathlib import Path
from typing import Mapping, NamedTuple

import jax
import numpy as np
import pandas as pd
import pyarrow as pa

from fdc_jax.control.gains import GAIN_FIELDS, Gains
from fdc_jax.model.real_plant import real_plant_for
from fdc_jax.model.robot import Robot
from fdc_jax.sim.rollout import simulate
from fdc_jax.sim.metrics import SUMMARY_METRICS, within_limits
from fdc_jax.studies.config import config_hash, SweepConfig, VARIABLES
from fdc_jax.studies.config_reader import as_config
from fdc_jax.control.targets import Trajectory
from fdc_jax.studies.batch_memory import available_memory_bytes, batch_memory_bytes, plan_batch_rows, samples_per_path
from fdc_jax.studies.path_cache import cached_trajectories
from fdc_jax.studies.designs import (design_gains, design_points, load_trajectories, model_variant, payload_body,
                                     stack_trajectories, study_robot, trajectory_digest)
from fdc_jax.common.benchmarking import process_age
from fdc_jax.common.devices import batch_mesh, host_device
from fdc_jax.common.files import write_json
from fdc_jax.studies.results import (device_label, library_version, _prepare_out_dir, part_path, read_part, write_part,
                                     write_table)

FORMAT = "fdc_jax.sweep/1"


class RowBatch(NamedTuple):
    """What varies from row to row within a batch."""

    gains: Gains  # leaves with a leading (B,) axis
    traj: jax.Array  # (B,) trajectory index
    payload: jax.Array  # (B,) [kg]
    inertia_scale: jax.Array  # (B,)


def row_metrics(nominal: Robot, real: Robot | None, trajs: Trajectory, limits, gains: Gains, traj, payload,
                inertia_scale, *, config, apply_to: str, set_payload: bool, scale: bool, unroll: int = 1,
                scalar: bool = False):
    """Metrics of one row: one gain set on path `traj` of `trajs` (read step by step, not copied), one variant."""
    T = trajs.t.shape[1]
    if apply_to == "nominal":
        nominal = model_variant(nominal, payload, inertia_scale, set_payload, scale)
    else:
        real = model_variant(real, payload, inertia_scale, set_payload, scale)
    metrics, _ = simulate(nominal, gains, trajs, config, limits, real=real, decimation=T, path=traj, unroll=unroll,
                          scalar=scalar)
    return metrics


@functools.partial(jax.jit, static_argnames=("config", "apply_to", "set_payload", "scale", "width", "mesh", "unroll",
                                             "scalar"))
def sweep_batch(nominal: Robot, real: Robot | None, trajs: Trajectory, limits, rows: RowBatch, *,
                config, apply_to: str, set_payload: bool, scale: bool, width: int, mesh, unroll: int = 1,
                scalar: bool = False):
    """Metrics of every row of a batch, the rows split evenly over the devices of `mesh`.

    Each device runs its rows `width` at a time (`lax.map` over `vmap`s of `row_metrics`), so the
    per-row arithmetic is the same program whatever the device count: results are bitwise equal
    on 1 or n devices when each device's share is a multiple of `width`.
    """
    one = functools.partial(row_metrics, config=config, apply_to=apply_to, set_payload=set_payload, scale=scale,
                            unroll=unroll, scalar=scalar)

    def local(nominal, real, trajs, limits, rows):
        n = rows.traj.shape[0]
        chunks = jax.tree_util.tree_map(lambda x: x.reshape((n // width, width) + x.shape[1:]), rows)
        out = jax.lax.map(lambda r: jax.vmap(functools.partial(one, nominal, real, trajs, limits))(*r), chunks)
        return jax.tree_util.tree_map(lambda x: x.reshape((n,) + x.shape[2:]), out)

    P = jax.sharding.PartitionSpec
    return jax.shard_map(local, mesh=mesh, in_specs=(P(), P(), P(), P(), P("batch")),
                         out_specs=P("batch"), check_vma=False)(nominal, real, trajs, limits, rows)


def _to_global(x: np.ndarray, sharding) -> jax.Array:
    """A global array from a host array every process holds in full."""
    return jax.make_array_from_callback(x.shape, sharding, lambda idx: x[idx])


def _to_host(tree):
    if jax.process_count() == 1:
        return jax.device_get(tree)
    from jax.experimental import multihost_utils
    return multihost_utils.process_allgather(tree, tiled=True)


def _rows_frame(ids: np.ndarray, metrics, g, t, v, plan) -> pa.Table:
    """One row per id: indices, parameters, resolved gains, every Metrics field, provenance (an Arrow table:
    built from the arrays without pandas' block copies, which took longer than writing the file)."""
    cols = {"row_id": ids, "gain_set": g, "trajectory": np.asarray(plan["traj_names"], dtype=object)[t],
            "trajectory_id": t, "variant": v, "payload_kg": plan["variants"][v, 0],
            "inertia_scale": plan["variants"][v, 1]}
    for i, name in enumerate(plan["axes"]):
        cols[name] = plan["params"][g, i]
    for k in GAIN_FIELDS:
        x = np.asarray(getattr(plan["gains"], k))[g]
        if x.ndim == 1:
            cols[f"gain_{k}"] = x
        else:
            cols.update({f"gain_{k}_{j + 1}": x[:, j] for j in range(x.shape[1])})
    for k, x in metrics._asdict().items():
        x = np.asarray(x)
        if x.ndim == 2:
            cols.update({f"{k}_{j + 1}": x[:, j].astype(np.float64) for j in range(x.shape[1])})
        else:
            cols[k] = x.astype(bool) if k == "diverged" else x.astype(np.float64)
    cols.update(plan["provenance"])
    cols = {k: np.repeat(val, len(ids)) if np.ndim(val) == 0 else val for k, val in cols.items()}
    # text as large_string, as pandas >= 3 writes it: parts of earlier runs concatenate without a cast
    return pa.table({k: pa.array(x, pa.large_string() if x.dtype.kind in "OU" else None) for k, x in cols.items()})


def run_sweep(config, out_dir, resume: bool = False, progress: bool = True, *, overwrite: bool = False,
              trajectories: Mapping[str, Trajectory] | None = None, distributed: bool = False) -> Path:
    """Run a sweep (a SweepConfig, a TOML path or a dict) into `out_dir`; return results.parquet.

    `trajectories` (name -> Trajectory) replaces the config's trajectories (notebooks, tests).
    `distributed` calls `init_distributed` first (multi-host; process 0 writes): True lets JAX find
    the cluster, a dict gives its arguments. The rows equal a one-process run's bit for bit when
    sweep.vector_width is set (the rows vmapped together then do not depend on the device count).
    The batch size is planned from memory before any compute (`batch_memory.plan_batch_rows`).
    The manifest's `last_run` times the stages, from the process's start (`started_s`) to results.parquet
    written (`total_s`).
    """
    started, t_enter = process_age(), time.perf_counter()  # NaN where /proc is missing: no start recorded
    if distributed:
        init_distributed(distributed)
    cfg: SweepConfig = as_config(config, "sweep")
    lead = jax.process_index() == 0
    out = Path(out_dir)
    n_traj = len(trajectories) if trajectories is not None else cfg.trajectories.count
    variants = np.array(cfg.models.table(), dtype=np.float64)  # (n_var, 2)
    n_rows = cfg.design.size * n_traj * len(variants)
    old = _prepare_out_dir(out, n_rows, resume, overwrite) if lead else None
    t0 = time.perf_counter()
    jax.devices()  # the backends start here (CUDA on a GPU)
    clock = {"started_s": started if np.isfinite(started) else None, "backend_s": time.perf_counter() - t0}
    B = _batch_rows(cfg, old, trajectories, n_rows, n_traj)
    with jax.enable_x64(cfg.study.dtype == "float64"):
        return _run(cfg, out, old, progress, trajectories, variants, lead, B, clock, t_enter)


class PeerLost(ConnectionError):
    """A distributed sweep lost a process mid-run: the parts written are kept, `resume=True` completes it."""


def _peer_lost(exc: Exception, out: Path, b: int, n_batches: int) -> PeerLost:
    kept = (f"{len(list((out / 'parts').glob('part-*.parquet')))} of {n_batches} batches are saved"
            if jax.process_index() == 0 else "the batches process 0 wrote are kept")
    first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
    return PeerLost(f"process {jax.process_index()} of {jax.process_count()} lost a peer during batch {b} ({first}); "
                    f"{kept} in {out / 'parts'}: run the sweep again with --resume")


def init_distributed(distributed: bool | dict = True) -> None:
    """`jax.distributed.initialize` once, with gloo for CPU collectives, before any JAX computation
    (parsing a config builds arrays, so the CLI calls this first). True: JAX finds the cluster
    (SLURM, ...); a dict: its arguments (coordinator_address, num_processes, process_id)."""
    if jax.distributed.is_initialized():
        return
    jax.config.update("jax_cpu_collectives_implementation", "gloo")
    jax.distributed.initialize(**(distributed if isinstance(distributed, dict) else {}))


def _batch_rows(cfg: SweepConfig, old, trajectories, n_rows: int, n_traj: int) -> int:
    """The rows per batch: requested, or resumed, or the most that fit; the same on every process."""
    samples = (int(np.asarray(next(iter(trajectories.values())).t).shape[0]) if trajectories
               else samples_per_path(cfg.study.duration, cfg.study.dt))
    requested = cfg.batch_size
    if requested is None and old is not None:
        requested = old.get("batch_rows")  # a resumed automatic size keeps the size it started with
    B = plan_batch_rows(requested, cfg.vector_width, n_rows, n_traj, samples, np.dtype(cfg.study.dtype).itemsize,
                        jax.device_count(), available_memory_bytes())
    if jax.process_count() > 1:
        from jax.experimental import multihost_utils
        B = int(multihost_utils.broadcast_one_to_all(np.int64(B)))
    return B


def _run(cfg: SweepConfig, out: Path, old, progress, trajectories, variants, lead, B: int, clock: dict,
         t_enter: float) -> Path:
    """The sweep after its plan; `clock` holds the stages timed before (started_s, backend_s), `t_enter` the
    perf_counter at `run_sweep`'s entry."""
    st = cfg.study
    dtype = np.dtype(st.dtype)
    control = st.controller()
    t_paths, cached = time.perf_counter(), False
    if trajectories is None:
        robot = study_robot(st)
        with host_device():  # another arm's paths are timed by the study's limits (the Indy7's are the paper's)
            path_limits = cfg.limits.limits()
        build = functools.partial(load_trajectories, cfg.trajectories, st.dt, st.duration, robot, path_limits)
        trajs, cached = cached_trajectories(cfg.trajectories, st.dt, st.duration, robot, path_limits, build)
    else:
        trajs = trajectories
    names = list(trajs)
    stacked = stack_trajectories(trajs, st.dt, dtype)
    t_paths = time.perf_counter() - t_paths
    chash, tdigest = config_hash(cfg), trajectory_digest(stacked)
    axes = [ax.name for ax in cfg.design.axes]
    params = design_points(cfg.design)
    with host_device():  # NumPy rows in the end: no operation compiled and launched on an accelerator
        gains, limits = design_gains(cfg.base.gains(st.dt, control.impedance), axes, params, st.dt), cfg.limits.limits()
    n_g, n_t, n_v = params.shape[0], len(names), len(variants)
    n_rows = n_g * n_t * n_v
    n_batches = -(-n_rows // B)
    plan = {"traj_names": names, "variants": variants, "axes": axes, "params": params, "gains": gains,
            "provenance": {"fdc_jax_version": library_version(), "config_hash": chash, "seed": cfg.design.seed,
                           "device": device_label(), "dtype": st.dtype, "mode": st.mode,
                           "saturation": control.saturation, "nric": st.nric}}
    samples, share = int(stacked.t.shape[1]), -(-B // jax.device_count())  # share: rows a device runs per batch
    manifest = {"format": FORMAT, "config_hash": chash, "trajectory_digest": tdigest,
                "fdc_jax_version": library_version(), "config": cfg.to_dict(), "trajectories": names,
                "n_gain_sets": n_g, "n_trajectories": n_t, "n_variants": n_v, "n_rows": n_rows,
                "batch_rows": B, "n_batches": n_batches, "samples_per_trajectory": samples,
                "batch_memory_estimate_bytes": batch_memory_bytes(share, min(cfg.vector_width or share, share), n_t,
                                                                  samples, dtype.itemsize),
                "row_order": "row_id = (gain_set * n_trajectories + trajectory_id) * n_variants + variant",
                "created": datetime.datetime.now(datetime.timezone.utc).isoformat(), "complete": False}
    if lead:
        if old is not None:
            for key in ("config_hash", "trajectory_digest", "n_rows", "batch_rows"):
                if old.get(key) != manifest[key]:
                    raise ValueError(f"cannot resume in {out}: its {key} is {old.get(key)!r}, this sweep's is "
                                     f"{manifest[key]!r} (another config; use a new out_dir or overwrite=True)")
            manifest["created"] = old.get("created", manifest["created"])
        (out / "parts").mkdir(exist_ok=True)
        for tmp in (out / "parts").glob(".*.tmp"):
            tmp.unlink(missing_ok=True)
        write_json(out / "manifest.json", manifest)

    ranges = [range(b * B, min((b + 1) * B, n_rows)) for b in range(n_batches)]
    done = np.array([lead and read_part(out, b, ranges[b], chash) is not None for b in range(n_batches)])
    if jax.process_count() > 1:
        from jax.experimental import multihost_utils
        done = np.asarray(multihost_utils.broadcast_one_to_all(done))

    # Device-resident inputs and the one compiled program.
    mesh = batch_mesh()
    n_dev = mesh.devices.size
    width = cfg.vector_width or -(-B // n_dev)  # rows vmapped together on one device
    Bp = -(-B // (n_dev * width)) * n_dev * width  # padded rows per batch
    rep = jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec())
    row_sh = jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec("batch"))
    nominal = study_robot(st, dtype)
    real = real_plant_for(nominal, st.real_model, dtype=dtype)[0] if st.nric else None
    target = nominal if cfg.models.apply_to == "nominal" else real
    set_payload = bool(cfg.models.payload_kg)
    if set_payload and payload_body(target) < 0:
        raise ValueError(f"models.payload_kg: model {target.path} has no 'payload' body "
                         f"(models/indy7_real.xml has one: set study.nric = true, models.apply_to = 'real')")
    put = lambda tree: jax.tree_util.tree_map(lambda x: _to_global(np.asarray(x), rep), tree)  # no cross-host put
    static = (put(nominal), put(real) if real is not None else None,
              jax.tree_util.tree_map(lambda x: _to_global(x, rep), stacked),
              jax.tree_util.tree_map(lambda x: _to_global(np.asarray(x, dtype), rep), limits))

    def rows_of(b):
        ids = np.arange(ranges[b].start, ranges[b].start + Bp).clip(max=ranges[b].stop - 1)  # pad: repeat last
        g, rest = np.divmod(ids, n_t * n_v)
        t, v = np.divmod(rest, n_v)
        batch = RowBatch(gains=jax.tree_util.tree_map(lambda x: np.asarray(x[g], dtype), gains),
                         traj=t.astype(np.int32), payload=variants[v, 0].astype(dtype),
                         inertia_scale=variants[v, 1].astype(dtype))
        return ids, g, t, v, jax.tree_util.tree_map(lambda x: _to_global(x, row_sh), batch)

    kw = dict(config=control, apply_to=cfg.models.apply_to, set_payload=set_payload,
              scale=bool(cfg.models.inertia_scale), width=width, mesh=mesh, unroll=cfg.unroll,
              scalar=cfg.scalar)
    todo = [b for b in range(n_batches) if not done[b]]
    timing = {**clock, "paths_s": t_paths, "paths_cached": cached, "compile_s": 0.0, "run_s": 0.0, "write_s": 0.0,
              "rows_run": 0}
    if todo:
        first = rows_of(todo[0])  # lowered with, then run: built once
        t0 = time.perf_counter()
        compiled = sweep_batch.lower(*static, first[-1], **kw).compile()
        timing["compile_s"] = time.perf_counter() - t0
        mem = compiled.memory_analysis()
        if mem is not None:
            timing["batch_memory_bytes"] = {k: int(getattr(mem, k)) for k in dir(mem) if k.endswith("_in_bytes")}
    if progress:
        from tqdm.auto import tqdm  # a notebook widget where available
    else:
        from tqdm import tqdm  # disabled: no widget warning in kernels without ipywidgets
    bar = tqdm(total=n_rows, initial=sum(len(ranges[b]) for b in range(n_batches) if done[b]), unit="row",
               desc=st.name, disable=not (progress and lead), dynamic_ncols=True)
    written = {}  # batch -> the table written by this run, assembled without reading it back
    with bar:
        for b in todo:
            ids, g, t, v, rows = first if b == todo[0] else rows_of(b)
            t0 = time.perf_counter()  # the call and the copy back: a GPU's loops run inside the call
            try:
                metrics = _to_host(compiled(*static, rows))
            except jax.errors.JaxRuntimeError as exc:  # a collective with a process that is gone
                if jax.process_count() == 1:
                    raise
                raise _peer_lost(exc, out, b, n_batches) from exc
            timing["run_s"] += time.perf_counter() - t0
            timing["rows_run"] += (n := len(ranges[b]))
            if lead:
                t0 = time.perf_counter()
                m = type(metrics)(*(np.asarray(x)[:n] for x in metrics))  # drop padding rows
                written[b] = write_part(out, b, _rows_frame(ids[:n], m, g[:n], t[:n], v[:n], plan), chash)
                timing["write_s"] += time.perf_counter() - t0
            bar.update(n)
    if jax.process_count() > 1:
        from jax.experimental import multihost_utils
        multihost_utils.sync_global_devices("fdc_jax.studies.sweep.parts")
    result = out / "results.parquet"
    if lead:
        t0 = time.perf_counter()
        _assemble(out, ranges, chash, result, written)
        timing["write_s"] += time.perf_counter() - t0
        if timing["started_s"] is not None:
            timing["total_s"] = timing["started_s"] + time.perf_counter() - t_enter  # process start to Parquet written
            timing["setup_s"] = timing["total_s"] - sum(timing[k] for k in ("started_s", "backend_s", "paths_s",
                                                                            "compile_s", "run_s", "write_s"))
        if timing["run_s"] > 0:
            timing["rows_per_s"] = timing["rows_run"] / timing["run_s"]
            timing["row_steps_per_s"] = timing["rows_per_s"] * samples
        write_json(out / "manifest.json", {**manifest, "complete": True, "device": device_label(),
                                            "padded_batch_rows": Bp, "vector_width": width, "last_run": timing})
    return result


def _assemble(out: Path, ranges, chash: str, result: Path, written: Mapping[int, pa.Table]) -> None:
    """results.parquet from every part, in row order (those `written` by this run as they were written, the
    others read back); raises if any part is missing or invalid."""
    tables = []
    for b, rows in enumerate(ranges):
        table = written.get(b)
        table = table if table is not None else read_part(out, b, rows, chash)
        if table is None:
            raise RuntimeError(f"part {part_path(out, b)} is missing or invalid after the sweep")
        tables.append(table.replace_schema_metadata(None))
    table = pa.concat_tables(tables, promote_options="permissive")  # string and large_string parts (pandas 2, 3)
    ids = table.column("row_id").to_numpy()
    if not np.array_equal(ids, np.arange(ranges[-1].stop)):
        raise RuntimeError("assembled rows are not exactly row_id 0..n-1")
    write_table(result, table)


def summarize(df: pd.DataFrame, by=("gain_set",)) -> pd.DataFrame:
    """Aggregates per group over the rows that did not diverge; diverged rows are only counted.

    Columns: the group keys, the design parameters, n_rows, n_diverged, and <metric>_mean /
    <metric>_max for `SUMMARY_METRICS` over non-diverged rows (NaN if all diverged), and `feasible`
    (no row diverged and every peak ratio <= 1, eq. (3)). `attrs["n_diverged"]` holds the total.
    """
    by = list(by)
    params = [c for c in VARIABLES if c in df.columns and c not in by]
    ok = df[~df["diverged"].astype(bool)]
    grouped = df.groupby(by, sort=True)
    res = pd.DataFrame({"n_rows": grouped.size(), "n_diverged": grouped["diverged"].sum().astype(int)})
    if params:
        res = res.join(grouped[params].first())
    metrics = [m for m in SUMMARY_METRICS if m in df.columns]
    agg = ok.groupby(by, sort=True)[metrics].agg(["mean", "max"])
    agg.columns = [f"{m}_{s}" for m, s in agg.columns]
    res = res.join(agg, how="left")
    res["feasible"] = within_limits(res["n_diverged"] > 0, res.get("qd_ratio_max_max", np.nan),
                                    res.get("qdd_ratio_max_max", np.nan))
    res = res.reset_index()
    res.attrs["n_diverged"] = int(df["diverged"].astype(bool).sum())
    res.attrs["n_rows"] = len(df)
    return res
