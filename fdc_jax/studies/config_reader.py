"""Reading study configs (TOML or dicts) into the frozen dataclasses of `fdc_jax.studies.config`.

pydantic validates each table against its dataclass; its first error becomes one line (`_message`), then the
rules that join fields and tables. Every error is a one-line ValueError with the key, the value and what is
allowed: ``study config frontier.toml: key 'vary.f_cut.range' must have lo < hi, got [200.0, 20.0]``.
"""

from __future__ import annotations

import dataclasses
import enum
import functools
import tomllib
import types
import typing
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import Field, TypeAdapter, ValidationError

from fdc_jax.common.devices import host_device
from fdc_jax.control.config import Impedance, Saturation
from fdc_jax.control.gains import TASK_DIM, nric_defaults
from fdc_jax.control.limits import limits_beside, read_limits_deg
from fdc_jax.model.robot import NOMINAL_MODEL, chain_nv
from fdc_jax.studies.config import (NONNEGATIVE, VARIABLES, Axis, BaseGains, Design, File, LimitSpec, ModelVariants,
                                    Real, Say, Study, SweepConfig, TrajectorySpec, TuneConfig, TuneSettings, rule)

_BOUNDS = ("greater_than", "greater_than_equal", "less_than", "less_than_equal")
_RANK = {"fdc": 1, **dict.fromkeys(_BOUNDS, 2), "too_short": 3}  # a field's type error first, then its rules
_WORDS = {"greater_than": "be > {gt:g}", "greater_than_equal": "be >= {ge:g}", "less_than": "be < {lt:g}",
          "less_than_equal": "be <= {le:g}", "finite_number": "be finite", "bool_type": "be true or false",
          "string_type": "be a string", "float_type": "be a number", "int_type": "be an integer",
          "int_from_float": "be an integer", "enum": "be a string", "literal_error": "be a string"}
_TOML_NAMES = {"random_n": "random.n", "random_seed": "random.seed"}  # fields the file names otherwise
_adapter = functools.cache(TypeAdapter)  # one validator per dataclass, built once


def _message(err: dict, raw, t) -> str:
    """One pydantic error on a value `raw` of field type `t`, as the rest of the line after the key."""
    meta, kind = [], err["type"]
    while typing.get_origin(t) in (Annotated, typing.Union, types.UnionType):  # to the base type
        t, *more = [a for a in typing.get_args(t) if a is not type(None)]  # Annotated[t, *more] or t | None
        meta += more
    choices = tuple(m.value for m in t) if isinstance(t, type) and issubclass(t, enum.Enum) else (
        typing.get_args(t) if typing.get_origin(t) is Literal else None)
    say = next((m for m in meta if isinstance(m, Say)), None)
    note = next((m.description for m in meta if getattr(m, "description", None)), None)
    if kind == "fdc":
        return err["msg"]
    if kind == "missing":
        return "is required" + (f": {note}" if note else f": one of {', '.join(choices)}" if choices else "")
    if say is not None:
        return f"{say}, got {raw!r}"
    if kind == "too_short":
        return "must not be empty"
    if kind in _BOUNDS:
        return f"must {_WORDS[kind].format(**err['ctx'])}{f' ({note})' if note else ''}, got {raw!r}"
    if kind in ("enum", "literal_error") and isinstance(raw, str) and choices:
        return f"must be one of {', '.join(choices)}, got {raw!r}"
    if kind in ("tuple_type", "list_type") or (len(err["loc"]) > 1 and kind != "finite_number"):
        return f"must be a list of numbers, got {raw!r}"
    return f"must {_WORDS[kind]}, got {raw!r}" if kind in _WORDS else f"is invalid ({err['msg']}), got {raw!r}"


@dataclasses.dataclass(frozen=True)
class _Range:
    """The `range` of a [vary.<gain>] table, an `Axis`'s lo and hi (its other keys are the Axis's)."""

    range: Annotated[tuple[Real, ...], Field(description="[lo, hi]"),
                     rule(lambda v: len(v) == 2, "must be [lo, hi], got {}"),
                     rule(lambda v: v[0] < v[1], "must have lo < hi, got {}")]


@dataclasses.dataclass(frozen=True)
class _LimitsFile:
    file: File  # a limits JSON


def _join(key: str, name: str) -> str:
    return f"{key}.{name}" if key else name


class Reader:
    """Reads the tables of one document (`what`, named `source` in messages): each validated, then the rules
    that join them. The study config's tables are its methods; `read` and `fail` serve any flat table too."""

    def __init__(self, data: dict, source: str, base_dir: Path, what: str = "study config"):
        self.data, self.source, self.base_dir, self.nv, self.what = data, source, base_dir, None, what

    def fail(self, key: str, msg: str, when: bool = True):
        """Raise the one-line error at `key` (if `when`): one line whatever the key or a path in it holds."""
        if when:
            line = f"{self.what} {self.source}: key '{key}' {msg}"
            raise ValueError("".join(c if c.isprintable() else repr(c)[1:-1] for c in line))

    def call(self, key: str, what: str, f, *args):
        """`f(*args)`, a ValueError or OSError of it failing at `key` as `what` and its message."""
        try:
            return f(*args)
        except (ValueError, OSError) as exc:
            self.fail(key, f"{what}{exc}")

    def table(self, value, key: str, allowed) -> dict:
        """`value` (None: empty) checked to be a table with keys in `allowed` (or a dataclass's fields)."""
        value = {} if value is None else value
        allowed = getattr(allowed, "__dataclass_fields__", allowed)
        self.fail(key, f"must be a table, got {type(value).__name__}", not isinstance(value, dict))
        for k in value:
            self.fail(_join(key, k), f"is unknown (expected one of: {', '.join(allowed)})", k not in allowed)
        return value

    def read(self, cls, value, key: str, allowed=None, **given):
        """Table `value` at `key` (keys in `allowed`, by default `cls`'s fields) validated into dataclass
        `cls`; `given`, fields not in the table or their defaults."""
        data = {**given, **self.table(value, key, allowed or cls)}
        try:
            return _adapter(cls).validate_python(data, context={"base_dir": self.base_dir, "nv": self.nv})
        except ValidationError as exc:  # the first field's first error
            fields = list(cls.__dataclass_fields__)
            err = min(exc.errors(), key=lambda e: (fields.index(e["loc"][0]), _RANK.get(e["type"], 0)))
        name = err["loc"][0]
        hint = typing.get_type_hints(cls, include_extras=True)[name]
        self.fail(_join(key, _TOML_NAMES.get(name, name)), _message(err, data.get(name), hint))

    def study(self) -> Study:
        s = self.read(Study, self.data.get("study"), "study")
        if s.nominal_model is not None or s.site != Study.site:
            nv = self.call("study.nominal_model" if s.nominal_model else "study.site", "is not a usable arm: ",
                           chain_nv, s.nominal_model or NOMINAL_MODEL, s.site)
            self.fail("study.nominal_model", f"has {nv} hinge joints; a 6-D task needs at least 6", nv < TASK_DIM)
            s = dataclasses.replace(s, nv=nv)
        self.fail("study.duration", f"must span at least two control periods ({2 * s.dt} s), got {s.duration}",
                  s.duration < 2 * s.dt)
        self.controller, self.nv = self.call("study", "gives an invalid controller: ", s.controller), s.nv
        return s

    def limits(self, study: Study) -> LimitSpec:
        """[limits]: qd_max_deg, qdd_max_deg (nv values or one), or `file` (a limits JSON, relative to the
        config). Default: eq. (24) for the Indy7; for another arm its <model>_limits.json if there is one."""
        t = self.table(self.data.get("limits"), "limits", ("qd_max_deg", "qdd_max_deg", "file"))
        self.fail("limits.file", "excludes qd_max_deg and qdd_max_deg: give one or the other",
                  "file" in t and len(t) > 1)
        path = self.read(_LimitsFile, t, "limits").file if "file" in t else None
        if not t and study.nominal_model is not None:
            path = str(beside) if (beside := limits_beside(study.nominal_model)).is_file() else None
            self.fail("limits", f"is required for a {study.nv}-joint arm (qd_max_deg, qdd_max_deg or file)",
                      path is None and study.nv != len(LimitSpec.qd_max_deg))
        if path is None:
            return self.read(LimitSpec, t, "limits")
        return LimitSpec(*self.call("limits.file", "", read_limits_deg, path, study.nv))

    def base(self, study: Study) -> BaseGains:
        t = self.table(self.data.get("base"), "base", BaseGains)
        self.fail("base.D", "and 'base.damping_ratio' are exclusive: give one", "D" in t and "damping_ratio" in t)
        ka, kp, ki = nric_defaults(study.nv)  # eq. (25) at nv 6
        damping = {"damping_ratio": None} if "D" in t else {}  # D given: no default ratio
        b = self.read(BaseGains, t, "base", Ka=ka, Kp=kp, Ki=(ki,) * study.nv, **damping)
        with host_device():  # a few operations: compiled for a GPU one by one, they took a second there
            self.call("base", "gives invalid gains: ", b.gains, study.dt, self.controller.impedance)
        return b

    def trajectories(self, key: str, seed: int, study: Study, payload=False) -> TrajectorySpec:
        t = dict(self.table(self.data.get(key), key, ("builtin", "files", "random") + ("payload_kg",) * payload))
        rt = self.table(t.pop("random"), f"{key}.random", ("n", "seed")) if "random" in t else None
        t.update({f"random_{k}": v for k, v in (rt or {}).items()})
        spec = self.read(TrajectorySpec, t, key, allowed=t, random_seed=seed)
        self.fail(f"{key}.random.n", "is required (number of random singular paths)", rt is not None and "n" not in rt)
        self.fail(f"{key}.payload_kg", "needs study.nric = true (the payload is the real plant's)",
                  spec.payload_kg is not None and not study.nric)
        self.fail(key, "selects no trajectory: give builtin, files or random", spec.count == 0)
        return spec

    def axis(self, name: str, t, kind: str) -> Axis:
        key = f"vary.{name}"
        self.fail(key, f"is not a gain that can vary (expected one of: {', '.join(VARIABLES)})", name not in VARIABLES)
        t = dict(self.table(t, key, ("range", "scale", "points")))
        lo, hi = self.read(_Range, {"range": t.pop("range")} if "range" in t else {}, key).range
        ax = self.read(Axis, t, key, name=name, lo=lo, hi=hi)
        zero = name in NONNEGATIVE and ax.scale != "log"  # b0 may start at 0 on a linear scale
        self.fail(f"{key}.range", f"must be {'>= 0' if zero else '> 0'}, got {[lo, hi]}",
                  lo < 0 or lo == 0 and not zero)
        self.fail(f"{key}.range", f"must have lo > 1 for the stable PD (D > dt K), got {[lo, hi]}",
                  name == "damping_ratio" and self.controller.impedance == Impedance.SPD and lo <= 1)
        self.fail(f"{key}.points", f"applies only to design.kind = 'grid', not '{kind}'", ax.points and kind != "grid")
        return ax

    def design(self, study: Study) -> Design:
        d = self.read(Design, self.data.get("design"), "design", ("kind", "n", "points", "seed"), axes=(),
                      seed=study.seed)
        vary = self.data.get("vary", {})
        self.fail("vary", "must be a non-empty table of [vary.<gain>] sections", not isinstance(vary, dict) or not vary)
        axes = tuple(self.axis(name, v, d.kind) for name, v in vary.items())
        grid, missing = d.kind == "grid", [ax.name for ax in axes if ax.points is None and d.points is None]
        for when, key, msg in (
                (grid and d.n is not None, "n", "does not apply to a grid (its size is the product of the points)"),
                (grid and missing, "points", f"is required for the grid axes {missing} (or give vary.<gain>.points)"),
                (not grid and d.n is None, "n", f"is required for a {d.kind} design (number of gain sets)"),
                (not grid and d.points is not None, "points", f"applies only to kind = 'grid', not '{d.kind}'")):
            self.fail(f"design.{key}", msg, when)
        return dataclasses.replace(d, axes=axes)

    def tune(self, study: Study) -> TuneSettings:
        s, cc = self.read(TuneSettings, self.data.get("tune"), "tune"), self.controller
        for when, key, msg in (
                ("f_cut" in s.params and cc.saturation == Saturation.NONE, "params",
                 f"includes f_cut but mode '{study.mode}' has no spring-force saturation"),
                ({"b0", "a"} & set(s.params) and not cc.joint_damping, "params",
                 f"includes b0/a but mode '{study.mode}' has no selective joint damping"),
                (s.line_search_paths != "batch" and not s.line_search, "line_search_paths",
                 f"{s.line_search_paths!r} needs tune.line_search >= 1 (trials to judge)"),
                (s.line_search_keep_inside and not s.line_search, "line_search_keep_inside",
                 "needs tune.line_search >= 1 (trials to judge)"),
                (s.descent == "common" and not s.tail_fraction > 0, "descent",
                 '"common" descends the tracking term and the tail together: it needs tune.tail_fraction > 0')):
            self.fail(f"tune.{key}", msg, when)
        return s


def parse_study_config(data: dict[str, Any], source: str = "<dict>",
                       base_dir: str | Path | None = None) -> SweepConfig | TuneConfig:
    """Validate a parsed TOML document (a dict, named `source` in messages) into a `SweepConfig` or
    `TuneConfig`; relative file paths resolve against `base_dir` (default: the working directory).

    Raises:
      ValueError: (one line, naming the source and field) for an invalid document.
    """
    if not isinstance(data, dict):
        raise ValueError(f"study config {source}: expected a table at top level")
    r = Reader(data, source, Path(base_dir) if base_dir is not None else Path.cwd())
    is_tune = "tune" in data
    tables = ("study", "base", "limits") + (("tune", "train", "holdout") if is_tune else
                                            ("design", "vary", "trajectories", "models", "sweep"))
    r.fail("tune", "cannot be combined with [design]/[vary]: a file is either a sweep or a tuning study",
           is_tune and ("design" in data or "vary" in data))
    r.fail("design", "is required (a sweep), or give [tune] (a tuning study)", not is_tune and "design" not in data)
    for k in data:
        r.fail(k, f"is unknown (expected one of: {', '.join(tables)})", k not in tables)
    study = r.study()
    base, limits = r.base(study), r.limits(study)
    for k in ("train", "holdout") if is_tune else ("trajectories",):
        r.fail(k, "is required: the trajectories to train on / to judge on" if is_tune else "is required", k not in data)
    if is_tune:
        return TuneConfig(study, base, limits, r.tune(study), r.trajectories("train", study.seed, study, payload=True),
                          r.trajectories("holdout", study.seed + 1, study, payload=True), source)
    design, traj = r.design(study), r.trajectories("trajectories", study.seed, study)
    models = r.read(ModelVariants, data.get("models"), "models", apply_to="real" if study.nric else "nominal")
    r.fail("models.apply_to", "= 'real' needs study.nric = true (without NRIC the real plant is not simulated)",
           models.apply_to == "real" and not study.nric)
    cfg = r.read(SweepConfig, data.get("sweep"), "sweep", ("batch_size", "vector_width", "unroll", "scalar"),
                 study=study, base=base, limits=limits, design=design, trajectories=traj, models=models, source=source)
    r.fail("sweep.scalar", f"needs study.backend = 'chain' (MJX's stages loop), got '{study.backend}'",
           cfg.scalar and study.backend != "chain")
    return cfg


def load_study_config(path: str | Path) -> SweepConfig | TuneConfig:
    """Read and validate a TOML study file (a sweep or a tuning study)."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"study config not found: {path}")
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"study config {path.name}: not valid TOML: {' '.join(str(exc).split())}") from None
    return parse_study_config(data, source=path.name, base_dir=path.parent)


def as_config(config, kind: str) -> SweepConfig | TuneConfig:
    """A config object from a path, a dict or a config; ValueError if it is not of `kind`."""
    config = load_study_config(config) if isinstance(config, (str, Path)) else (
        parse_study_config(config) if isinstance(config, dict) else config)
    if getattr(config, "kind", None) != kind:
        raise ValueError(f"expected a {kind} study config, got {type(config).__name__}")
    return config
