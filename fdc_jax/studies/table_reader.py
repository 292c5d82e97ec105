"""Typed, key-checked access to the tables of a study config (TOML or dicts).

`TableReader` is what `fdc_jax.studies.config_reader` reads every table through: it rejects
unknown keys and values of the wrong type or range with one line that names the key path.
"""

from __future__ import annotations

import math
from pathlib import Path


class TableReader:
    """Typed access to a TOML table that remembers the key path and rejects unknown keys."""

    def __init__(self, source: str, base_dir: Path):
        self.source, self.base_dir = source, base_dir

    def fail(self, key: str, msg: str):
        key = "".join(c if c.isprintable() else repr(c)[1:-1] for c in key)  # one line, whatever the key holds
        raise ValueError(f"study config {self.source}: key '{key}' {msg}")

    def table(self, value, key: str, allowed) -> dict:
        """`value` (None: empty) checked to be a table with keys in `allowed`."""
        value = {} if value is None else value
        if not isinstance(value, dict):
            self.fail(key, f"must be a table, got {type(value).__name__}")
        for k in value:
            if k not in allowed:
                self.fail(f"{key}.{k}", f"is unknown (expected one of: {', '.join(allowed)})")
        return value

    def number(self, t: dict, prefix: str, key: str, default, *, integer=False, positive=False,
               nonnegative=False, allow_none=False):
        path = f"{prefix}.{key}"
        if key not in t:
            return default
        v = t[key]
        if allow_none and v == "auto":
            return None
        if isinstance(v, bool) or not isinstance(v, (int, float)) or (integer and not isinstance(v, int)):
            self.fail(path, f"must be {'an integer' if integer else 'a number'}, got {v!r}")
        if not math.isfinite(v):
            self.fail(path, f"must be finite, got {v!r}")
        if positive and v <= 0:
            self.fail(path, f"must be > 0, got {v!r}")
        if nonnegative and v < 0:
            self.fail(path, f"must be >= 0, got {v!r}")
        return int(v) if integer else float(v)

    def string(self, t: dict, prefix: str, key: str, default, choices=None):
        path = f"{prefix}.{key}"
        if key not in t:
            return default
        v = t[key]
        if not isinstance(v, str):
            self.fail(path, f"must be a string, got {v!r}")
        if choices is not None and v not in choices:
            self.fail(path, f"must be one of {', '.join(choices)}, got '{v}'")
        return v

    def boolean(self, t: dict, prefix: str, key: str, default):
        if key not in t:
            return default
        if not isinstance(t[key], bool):
            self.fail(f"{prefix}.{key}", f"must be true or false, got {t[key]!r}")
        return t[key]

    def vector(self, t: dict, prefix: str, key: str, default, n=6, nonempty=False, positive=False,
               nonnegative=False):
        """A list of numbers (length n, or a scalar broadcast to n when n is not None)."""
        path = f"{prefix}.{key}"
        if key not in t:
            return default
        v = t[key]
        if n is not None and isinstance(v, (int, float)) and not isinstance(v, bool):
            v = [v] * n
        if not isinstance(v, list) or any(isinstance(x, bool) or not isinstance(x, (int, float)) for x in v):
            self.fail(path, f"must be a list of numbers, got {v!r}")
        if n is not None and len(v) != n:
            self.fail(path, f"must have {n} entries, got {len(v)}")
        if nonempty and not v:
            self.fail(path, "must not be empty")
        if not all(math.isfinite(x) for x in v):
            self.fail(path, f"must be finite, got {v!r}")
        if positive and any(x <= 0 for x in v):
            self.fail(path, f"must be > 0, got {v!r}")
        if nonnegative and any(x < 0 for x in v):
            self.fail(path, f"must be >= 0, got {v!r}")
        return tuple(float(x) for x in v)

    def path(self, key: str, p) -> str:
        if not isinstance(p, str) or "\x00" in p or not p:
            self.fail(key, f"must be a file path (a non-empty string), got {p!r}")
        try:
            q = Path(p).expanduser()
            return str(q if q.is_absolute() else (self.base_dir / q).resolve())
        except (RuntimeError, OSError) as exc:
            self.fail(key, f"is not a usable path: {p!r} ({exc})")
