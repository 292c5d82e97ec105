"""Result files of the studies: atomic writes, Parquet parts, the output folder."""

from __future__ import annotations

import contextlib
import importlib.metadata
import json
from pathlib import Path

import jax
import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from fdc_jax.common.files import atomic_write_bytes, ensure_writable_dir



_BYTES_PER_ROW = 150 * 8  # ~150 float columns, for the free-space check


def library_version() -> str:
    """The installed fdc_jax version, recorded in every result row ("unknown" if not installed).

    Returns:
      The version string.
    """
    try:
        return importlib.metadata.version("fdc_jax")
    except importlib.metadata.PackageNotFoundError:
        return "unknown"


def device_label() -> str:
    """The JAX platform, device kind and count, recorded in every result row.

    Returns:
      "<platform>:<device kind> x<count>".
    """
    d = jax.devices()[0]
    return f"{d.platform}:{getattr(d, 'device_kind', d.platform)} x{jax.device_count()}"


def git_commit(cwd: str | Path | None = None) -> str:
    """The checked-out commit that a study's results record ("" outside a git checkout)."""
    import subprocess
    try:
        return subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True, cwd=cwd).stdout.strip()
    except OSError:
        return ""



def start_run(config: str | Path, out: str | Path, cache_dir: str | None = None) -> Path:
    """A study driver's start: float64, XLA's persistent compilation cache in `cache_dir` (if
    given; the drivers pass $FDC_JAX_CACHE_DIR, as the fdc-jax command does), the output folder
    made and the config copied into it as config.toml.

    Returns:
      The output folder.
    """
    import shutil
    jax.config.update("jax_enable_x64", True)
    if cache_dir:
        jax.config.update("jax_compilation_cache_dir", cache_dir)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    shutil.copy(config, out / "config.toml")
    return out


def part_path(out: Path, batch: int) -> Path:
    """Where batch `batch`'s rows are stored.

    Args:
      out: the study's output folder.
      batch: batch index.

    Returns:
      out/parts/part-<batch:06d>.parquet.
    """
    return out / "parts" / f"part-{batch:06d}.parquet"


def write_table(path: Path, table: pa.Table) -> None:
    """`table` as Parquet at `path`, atomically; dictionary encoding for its text columns only (for the
    float columns it is tried and given up per column chunk, which doubles the time of a write)."""
    text = [f.name for f in table.schema if pa.types.is_string(f.type) or pa.types.is_large_string(f.type)]
    atomic_write_bytes(path, lambda f: pq.write_table(table, f, use_dictionary=text))


def write_part(out: Path, batch: int, df: pa.Table | pd.DataFrame, chash: str) -> pa.Table:
    """One batch's rows as parts/part-<batch>.parquet, atomically; returns the table written.

    Args:
      out: the study's output folder.
      batch: batch index.
      df: the batch's rows (an Arrow table, or a DataFrame).
      chash: config hash, stored in the file's metadata.
    """
    table = df if isinstance(df, pa.Table) else pa.Table.from_pandas(df, preserve_index=False)
    meta = {**(table.schema.metadata or {}), b"fdc_jax": json.dumps({"config_hash": chash, "batch": batch}).encode()}
    table = table.replace_schema_metadata(meta)
    write_table(part_path(out, batch), table)
    return table


def read_part(out: Path, batch: int, rows: range, chash: str) -> pa.Table | None:
    """The part of `batch` if it exists, reads back, and holds exactly `rows` of this config.

    Args:
      out: the study's output folder.
      batch: batch index.
      rows: the row ids the part must hold.
      chash: config hash the part must carry.

    Returns:
      The `pyarrow.Table`, or None (missing, truncated, foreign or unreadable: recompute).
    """
    path = part_path(out, batch)
    if not path.is_file():
        return None
    try:
        table = pq.read_table(path)
        meta = json.loads(table.schema.metadata[b"fdc_jax"])
        ids = table.column("row_id").to_numpy()
    except Exception:  # truncated, foreign or unreadable: recompute
        return None
    if meta.get("config_hash") != chash or not np.array_equal(ids, np.arange(rows.start, rows.stop)):
        return None
    return table


def _prepare_out_dir(out: Path, n_rows: int, resume: bool, overwrite: bool) -> dict | None:
    """Check out_dir is writable with room to spare; return the old manifest when resuming."""
    ensure_writable_dir(out, need_bytes=3 * n_rows * _BYTES_PER_ROW + (1 << 20))
    manifest = out / "manifest.json"
    entries = [p for p in out.iterdir() if not p.name.startswith(".write-test")]
    if not entries:
        return None
    if resume:
        if not manifest.is_file():
            raise ValueError(f"cannot resume in {out}: it is not empty and has no manifest.json")
        return json.loads(manifest.read_text())
    if not overwrite:
        raise ValueError(f"output directory {out} is not empty: pass resume=True to continue the sweep "
                         f"or overwrite=True to replace its results")
    for p in [manifest, out / "results.parquet", *(out / "parts").glob("*part-*")]:
        with contextlib.suppress(FileNotFoundError):
            p.unlink()
    return None


