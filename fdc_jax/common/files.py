"""Output folders and files: the one check of a writable destination, atomic writes, strict JSON; reading TOML."""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import tomllib
from pathlib import Path


def ensure_writable_dir(out: str | os.PathLike, what: str = "output directory", need_bytes: int = 0) -> Path:
    """Create `out` if needed and check that a file can be written there with `need_bytes` free.

    Args:
      out: the folder.
      what: how error messages name it.
      need_bytes: free space required [bytes] (0: no check).

    Returns:
      `out` as a Path.

    Raises:
      OSError: one line naming the folder and the problem (not writable, too little space).
    """
    out = Path(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / f".write-test.{os.getpid()}"
        probe.write_bytes(b"ok")
        probe.unlink()
    except OSError as exc:
        raise OSError(f"{what} {out} is not writable: {exc.strerror or exc}") from None
    if need_bytes:
        free = shutil.disk_usage(out).free
        if free < need_bytes:
            raise OSError(f"{what} {out} has {free / 2**20:.2f} MiB free, about {need_bytes / 2**20:.2f} MiB "
                          f"are needed")
    return out


def check_parent_writable(path: str | os.PathLike | None, what: str) -> None:
    """Check, before any compute, that a file can be written at `path`.

    Args:
      path: the file to be written, or None (nothing to check).
      what: how the message names it (e.g. "--out").

    Raises:
      ValueError: one line, if the folder of `path` does not exist or is not writable.
    """
    if path is None:
        return
    parent = Path(path).resolve().parent
    if not parent.is_dir():
        raise ValueError(f"{what}: directory {parent} does not exist")
    if not os.access(parent, os.W_OK):
        raise ValueError(f"{what}: directory {parent} is not writable")


def _fsync_dir(path: Path) -> None:
    with contextlib.suppress(OSError):  # not every file system lets a directory be opened
        fd = os.open(path, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def atomic_write_bytes(path: Path, write) -> None:
    """Write a file atomically: readers see the old file or the whole new one, never a part.

    Args:
      path: the destination.
      write: a function of the open binary file that writes the content.

    The content goes to a temporary name beside `path`, is fsynced, then os.replace'd onto `path`
    and the folder is fsynced.
    """
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with open(tmp, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    finally:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
    _fsync_dir(path.parent)


def to_json(obj) -> str:
    """Strict JSON text of `obj`.

    Args:
      obj: plain data; NumPy values become lists or numbers, paths strings.

    Returns:
      Two-space indented JSON with a final newline.

    Raises:
      ValueError: if `obj` holds NaN or Infinity (strict JSON has none: write None instead).
    """
    return json.dumps(obj, indent=2, allow_nan=False, default=_plain) + "\n"


def _plain(x):
    """numpy scalars and arrays, paths: their plain-Python form for `to_json`."""
    if hasattr(x, "tolist"):
        return x.tolist()
    if isinstance(x, os.PathLike):
        return os.fspath(x)
    return str(x)


def write_json(path: str | os.PathLike, obj) -> None:
    """Write `obj` to `path` as strict JSON (`to_json`), atomically (`atomic_write_bytes`)."""
    text = to_json(obj).encode()
    atomic_write_bytes(Path(path), lambda f: f.write(text))


def markdown_table(df, digits: int = 3) -> str:
    """A DataFrame as a Markdown table: floats to `digits` significant digits, the rest as str."""
    fmt = lambda v: f"{v:.{digits}g}" if isinstance(v, float) else str(v)
    lines = ["| " + " | ".join(map(str, df.columns)) + " |", "|" + "---|" * len(df.columns)]
    lines += ["| " + " | ".join(fmt(v) for v in row) + " |" for row in df.itertuples(index=False)]
    return "\n".join(lines) + "\n"


def read_toml(path: str | os.PathLike, what: str = "config") -> dict:
    """The TOML file `path` as a dict.

    Raises:
      ValueError: one line, ``<what> <path>: <why>``, for a file that cannot be read or is not TOML.
    """
    try:
        return tomllib.loads(Path(path).read_text())
    except (OSError, tomllib.TOMLDecodeError) as e:
        raise ValueError(f"{what} {path}: {' '.join(str(e).split())}") from None
