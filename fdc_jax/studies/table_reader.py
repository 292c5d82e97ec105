"""A TOML table read into a dataclass of `fdc_jax.studies.config` by pydantic, errors in one line.

`TableReader.read` runs pydantic's `TypeAdapter` over the dataclass's own annotations and turns its
first error into ``study config a.toml: key 'study.dt' must be > 0, got -1``: the key, the value and
what is allowed (the bound and the field's `description`, the choices, or the field's `Say`).
"""

from __future__ import annotations

import dataclasses
import enum
import functools
import types
import typing
from pathlib import Path
from typing import Annotated, Literal

from pydantic import AfterValidator, TypeAdapter, ValidationError, ValidationInfo
from pydantic_core import PydanticCustomError


@dataclasses.dataclass(frozen=True)
class Say:
    """Field metadata: what the field must be, said in place of pydantic's words."""

    text: str


def fail(msg: str):
    """Inside a validator: fail with `msg`, the rest of the line after the key."""
    raise PydanticCustomError("fdc", msg)


def rule(ok, msg: str) -> AfterValidator:
    """A validator failing with `msg` (its {} the value as a list) unless `ok(value)`."""
    return AfterValidator(lambda v: v if ok(v) else fail(msg.format(list(v))))


def resolve_path(p, info: ValidationInfo):
    """A file path; a relative one resolved against the config's folder (the validation context)."""
    if isinstance(p, str) and ("\x00" in p or not p):
        fail(f"must be a file path (a non-empty string), got {p!r}")
    try:
        q = Path(p).expanduser() if isinstance(p, str) else None
        return p if q is None else str(q if q.is_absolute() else (info.context["base_dir"] / q).resolve())
    except (RuntimeError, OSError) as exc:
        fail(f"is not a usable path: {p!r} ({exc})")


def per_joint(n: int | None = None):
    """A validator: one number broadcast to n entries, a list of numbers checked to have n (n None:
    the context's nv, the arm's joints)."""
    def check(v, info: ValidationInfo):
        size, number = n or info.context["nv"], lambda x: isinstance(x, (int, float)) and not isinstance(x, bool)
        if number(v):
            return [v] * size
        if isinstance(v, list) and all(map(number, v)) and len(v) != size:
            fail(f"must have {size} entries, got {len(v)}")
        return v
    return check


def _names(cls) -> list[str]:
    return [f.name for f in dataclasses.fields(cls)]


@functools.cache
def _adapter(kind) -> TypeAdapter:
    return TypeAdapter(kind)


def _hint(t):
    """(choices, Say text, description) of a field annotation `t` (None where it has none)."""
    say = note = None
    while typing.get_origin(t) in (Annotated, typing.Union, types.UnionType):
        if typing.get_origin(t) is Annotated:
            say = next((m.text for m in t.__metadata__ if isinstance(m, Say)), say)
            note = next((m.description for m in t.__metadata__ if getattr(m, "description", None)), note)
            t = t.__origin__
        else:
            t = next(a for a in typing.get_args(t) if a is not type(None))
    if isinstance(t, type) and issubclass(t, enum.Enum):
        return tuple(m.value for m in t), say, note
    return (typing.get_args(t) if typing.get_origin(t) is Literal else None), say, note


_BOUNDS = {"greater_than": ("gt", ">"), "greater_than_equal": ("ge", ">="), "less_than": ("lt", "<"),
           "less_than_equal": ("le", "<=")}
_LATER = {"fdc": 1, **dict.fromkeys(_BOUNDS, 2), "too_short": 3}  # a field's type error first, then its rules
_WORDS = {"finite_number": "be finite", "bool_type": "be true or false", "string_type": "be a string",
          "float_type": "be a number", "int_type": "be an integer", "int_from_float": "be an integer",
          "enum": "be a string", "literal_error": "be a string"}


def _message(err: dict, raw, choices, say, note) -> str:
    """One pydantic error, as the rest of the line after the key."""
    kind, ctx = err["type"], err.get("ctx") or {}
    if kind == "fdc":
        return err["msg"]
    if kind == "missing":
        return "is required" + (f": {note}" if note else f": one of {', '.join(choices)}" if choices else "")
    if say is not None:
        return f"{say}, got {raw!r}"
    if kind in _BOUNDS:
        return f"must be {_BOUNDS[kind][1]} {ctx[_BOUNDS[kind][0]]:g}{f' ({note})' if note else ''}, got {raw!r}"
    if kind == "too_short":
        return "must not be empty"
    if kind in ("enum", "literal_error") and isinstance(raw, str) and choices:
        return f"must be one of {', '.join(choices)}, got {raw!r}"
    if kind in ("tuple_type", "list_type") or (len(err["loc"]) > 1 and kind != "finite_number"):
        return f"must be a list of numbers, got {raw!r}"
    return f"must {_WORDS[kind]}, got {raw!r}" if kind in _WORDS else f"is invalid ({err['msg']}), got {raw!r}"


class TableReader:
    """Reads the tables of one study config; every error is one line naming the source and key."""

    def __init__(self, source: str, base_dir: Path):
        self.source, self.base_dir = source, base_dir

    def fail(self, key: str, msg: str):
        key = "".join(c if c.isprintable() else repr(c)[1:-1] for c in key)  # one line, whatever the key holds
        raise ValueError(f"study config {self.source}: key '{key}' {msg}")

    def table(self, value, key: str, allowed) -> dict:
        """`value` (None: empty) checked to be a table with keys in `allowed` (or a dataclass's fields)."""
        value, allowed = {} if value is None else value, _names(allowed) if isinstance(allowed, type) else allowed
        if not isinstance(value, dict):
            self.fail(key, f"must be a table, got {type(value).__name__}")
        for k in value:
            if k not in allowed:
                self.fail(f"{key}.{k}", f"is unknown (expected one of: {', '.join(allowed)})")
        return value

    def fail_if(self, condition: bool, key: str, msg: str):
        if condition:
            self.fail(key, msg)

    def read(self, cls, value, key: str, allowed=None, rename=None, nv: int | None = None, **given):
        """Table `value` at `key` (keys in `allowed`, by default `cls`'s fields) validated into dataclass
        `cls`: TOML names mapped to fields by `rename`; `given`, fields not in the table or their defaults."""
        t, rename = self.table(value, key, cls if allowed is None else allowed), rename or {}
        data = {**given, **{rename.get(k, k): v for k, v in t.items()}}
        try:
            return _adapter(cls).validate_python(data, context={"base_dir": self.base_dir, "nv": nv})
        except ValidationError as exc:  # the first field's first error
            fields = _names(cls)
            err = min(exc.errors(), key=lambda e: (fields.index(e["loc"][0]), _LATER.get(e["type"], 0)))
        name = err["loc"][0]
        toml = {v: k for k, v in rename.items()}.get(name, name)
        hint = _hint(typing.get_type_hints(cls, include_extras=True)[name])
        self.fail(f"{key}.{toml}", _message(err, data.get(name), *hint))

    def value(self, kind, v, key: str):
        """One value at `key` validated as type `kind`."""
        try:
            return _adapter(kind).validate_python(v, context={"base_dir": self.base_dir})
        except ValidationError as exc:
            self.fail(key, _message(exc.errors()[0], v, *_hint(kind)))
