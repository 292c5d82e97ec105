"""NAME=VALUE overrides of a run's settings, each checked against the settings it may change.

One reader for every place a setting is given on a command line: `fdc-jax study --set`, the study
drivers' `--set` (`studies/compare_fronts.py`) and the variants of a contestant written into its name
(`fdc_jax.studies.front_contestants`). A value is read as a TOML value (``3``, ``0.05``, ``[10, 11]``,
``true``) and must be of its setting's type (a whole number also passes for a number); a setting of
any other type (text, a choice of words) takes the text as written. Every error is one ValueError line
naming the item: an unknown name (with the known ones), a value that is not TOML, or one of the wrong type.
"""

from __future__ import annotations

import enum
import tomllib
import types
import typing

_TOML = (bool, int, float, list, dict)  # types read as TOML values
_WORDS = {bool: "true or false", int: "a whole number", float: "a number", list: "a TOML list [...]",
          dict: "a TOML table {...}"}


def kind_of(hint) -> type:
    """The kind `parse_value` reads for a field of type hint `hint` (Annotated, optional): bool, int, float,
    list (a tuple or list), str (text, a Literal or an enum); `object` where the hint allows a number or a word."""
    args = [a for a in typing.get_args(hint) if a is not type(None)]
    origin = typing.get_origin(hint)
    if origin is typing.Annotated:
        return kind_of(args[0])
    if origin in (typing.Union, types.UnionType):
        kinds = {kind_of(a) for a in args}
        return kinds.pop() if len(kinds) == 1 else object
    if origin in (tuple, list) or hint in (tuple, list):
        return list
    if origin is typing.Literal or (isinstance(hint, type) and issubclass(hint, enum.Enum)):
        return str
    return hint if hint in _TOML else str


def parse_value(text: str, kind: type):
    """The value of the text `text` for a setting of type `kind` (module docstring); kind `object`: the TOML
    value the text is, else the text.

    Raises:
      ValueError: ``'<text>' is not <what kind asks>`` (the caller names the setting).
    """
    if kind not in _TOML and kind is not object:
        return text.strip()
    try:
        v = tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        if kind is object:
            return text.strip()
        raise ValueError(f"{text!r} is not {_WORDS[kind]}") from None
    return v if kind is object else typed(v, kind, repr(text))


def typed(v, kind: type, shown: str | None = None):
    """v as a setting of type `kind` in `_TOML` (a whole number passes for a number, a bool for neither).

    Raises:
      ValueError: ``<shown, or v's repr> is not <what kind asks>``.
    """
    ok = (isinstance(v, (int, float)) and not isinstance(v, bool)) if kind is float else (
        isinstance(v, kind) and not (kind is int and isinstance(v, bool)))
    if not ok:
        raise ValueError(f"{shown or repr(v)} is not {_WORDS.get(kind, 'text')}")
    return float(v) if kind is float else v


def parse_overrides(items, kinds: dict[str, type], what: str = "--set") -> dict:
    """{name: value} of the NAME=VALUE strings `items`, later items winning.

    Args:
      items: the strings, e.g. ``["heldout_seed=4242", "seeds=[10, 11, 12]"]``.
      kinds: {name: type} of the settings that may be changed.
      what: where the items came from, the first words of every error.

    Raises:
      ValueError: one line, ``<what> 'x=1': expected NAME=VALUE with NAME one of ...`` for an unknown
        name or a missing '=', ``<what> n: '1.5' is not a whole number`` for a bad value.
    """
    out = {}
    for item in items:
        name, eq, text = item.partition("=")
        name = name.strip()
        if not eq or name not in kinds:
            raise ValueError(f"{what} {item!r}: expected NAME=VALUE with NAME one of {', '.join(sorted(kinds))}")
        try:
            out[name] = parse_value(text, kinds[name])
        except ValueError as e:
            raise ValueError(f"{what} {name}: {e}") from None
    return out
