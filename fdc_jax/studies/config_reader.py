"""Reading study configs (TOML or dicts) into the frozen dataclasses of `fdc_jax.studies.config`: each
table validated against its dataclass's annotations (`TableReader.read`), then the rules that join
fields and tables. Every error is a ValueError of one line that names the key, e.g.
``study config frontier.toml: key 'vary.f_cut.range' must have lo < hi, got [200.0, 20.0]``.
"""

from __future__ import annotations

import dataclasses
import tomllib
from pathlib import Path
from typing import Annotated, Any

from pydantic import Field

from fdc_jax.control.gains import TASK_DIM, nric_defaults
from fdc_jax.control.limits import read_limits_deg
from fdc_jax.model.robot import NOMINAL_MODEL, chain_nv
from fdc_jax.studies.config import (_NONNEGATIVE, VARIABLES, Axis, BaseGains, Design, File, LimitSpec, ModelVariants,
                                    Points, Real, Scale, Study, SweepConfig, TrajectorySpec, TuneConfig, TuneSettings)
from fdc_jax.studies.table_reader import TableReader, rule


@dataclasses.dataclass(frozen=True)
class _Vary:
    """A [vary.<gain>] table as written; read into an `Axis`."""

    range: Annotated[tuple[Real, ...], Field(description="[lo, hi]"), rule(lambda v: len(v) == 2, "must be [lo, hi], "
                     "got {}"), rule(lambda v: v[0] < v[1], "must have lo < hi, got {}")]
    scale: Scale = "linear"
    points: Points | None = None


def _study(r: TableReader, data: dict) -> Study:
    s = r.read(Study, data.get("study"), "study")
    if s.nominal_model is not None or s.site != Study.site:
        try:
            nv = chain_nv(s.nominal_model or NOMINAL_MODEL, s.site)
        except ValueError as exc:
            r.fail("study.nominal_model" if s.nominal_model else "study.site", f"is not a usable arm: {exc}")
        r.fail_if(nv < TASK_DIM, "study.nominal_model", f"has {nv} hinge joints; a 6-D task needs at least 6")
        s = dataclasses.replace(s, nv=nv)
    r.fail_if(s.duration < 2 * s.dt, "study.duration",
              f"must span at least two control periods ({2 * s.dt} s), got {s.duration}")
    try:
        s.controller()
    except ValueError as exc:
        r.fail("study", f"gives an invalid controller: {exc}")
    return s


def _limits(r: TableReader, data: dict, study: Study) -> LimitSpec:
    """[limits]: qd_max_deg, qdd_max_deg (nv values or one), or `file` (a limits JSON, relative to the
    config). Default: eq. (24) for the Indy7; for another arm its <model>_limits.json if there is one."""
    t = r.table(data.get("limits"), "limits", ("qd_max_deg", "qdd_max_deg", "file"))
    r.fail_if("file" in t and len(t) > 1, "limits.file", "excludes qd_max_deg and qdd_max_deg: give one or the other")
    path = r.value(File, t["file"], "limits.file") if "file" in t else None
    if not t and study.nominal_model is not None:
        beside = Path(study.nominal_model).with_name(Path(study.nominal_model).stem + "_limits.json")
        path = str(beside) if beside.is_file() else None
        r.fail_if(path is None and study.nv != len(LimitSpec.qd_max_deg), "limits",
                  f"is required for a {study.nv}-joint arm (qd_max_deg, qdd_max_deg or file)")
    if path is not None:
        try:
            return LimitSpec(*read_limits_deg(path, study.nv))
        except ValueError as exc:
            r.fail("limits.file", str(exc))
    return r.read(LimitSpec, t, "limits", nv=study.nv)


def _base(r: TableReader, data: dict, study: Study) -> BaseGains:
    t = r.table(data.get("base"), "base", BaseGains)
    r.fail_if("D" in t and "damping_ratio" in t, "base.D", "and 'base.damping_ratio' are exclusive: give one")
    given = {"damping_ratio": None} if "D" in t else {}
    if study.nv != len(BaseGains.Ka):
        ka, kp, ki = nric_defaults(study.nv)
        given.update(Ka=ka, Kp=kp, Ki=(ki,) * study.nv)
    b = r.read(BaseGains, t, "base", nv=study.nv, **given)
    try:
        b.gains(study.dt, study.controller().impedance)
    except ValueError as exc:
        r.fail("base", f"gives invalid gains: {exc}")
    return b


def _trajectories(r: TableReader, data: dict, key: str, seed: int, study: Study, payload=False) -> TrajectorySpec:
    t = dict(r.table(data.get(key), key, ("builtin", "files", "random") + (("payload_kg",) if payload else ())))
    rt = r.table(t.pop("random"), f"{key}.random", ("n", "seed")) if "random" in t else None
    t.update({f"random.{k}": v for k, v in (rt or {}).items()})
    spec = r.read(TrajectorySpec, t, key, allowed=t, rename={"random.n": "random_n", "random.seed": "random_seed"},
                  random_seed=seed)
    r.fail_if(rt is not None and "n" not in rt, f"{key}.random.n", "is required (number of random singular paths)")
    r.fail_if(study.nv != TASK_DIM and bool(spec.builtin or spec.random_n), key, "builtin and random paths are built "
              f"on the Indy7's 6-joint singular postures; give files for the {study.nv}-joint arm")
    r.fail_if(spec.payload_kg is not None and not study.nric, f"{key}.payload_kg",
              "needs study.nric = true (the payload is the real plant's)")
    r.fail_if(spec.count == 0, key, "selects no trajectory: give builtin, files or random")
    return spec


def _axis(r: TableReader, name: str, t, design_kind: str, impedance: str) -> Axis:
    key = f"vary.{name}"
    r.fail_if(name not in VARIABLES, key, f"is not a gain that can vary (expected one of: {', '.join(VARIABLES)})")
    v = r.read(_Vary, t, key)
    (lo, hi), log, rng = v.range, v.scale == "log", list(v.range)
    r.fail_if(lo < 0 or (lo == 0 and (name not in _NONNEGATIVE or log)), f"{key}.range",
              f"must be {'> 0' if log or name not in _NONNEGATIVE else '>= 0'}, got {rng}")
    r.fail_if(name == "damping_ratio" and impedance == "spd" and lo <= 1, f"{key}.range",
              f"must have lo > 1 for the stable PD (D > dt K), got {rng}")
    r.fail_if(v.points is not None and design_kind != "grid", f"{key}.points",
              f"applies only to design.kind = 'grid', not '{design_kind}'")
    return Axis(name, lo, hi, v.scale, v.points)


def _design(r: TableReader, data: dict, study: Study) -> Design:
    d = r.read(Design, data.get("design"), "design", allowed=("kind", "n", "points", "seed"), axes=(), seed=study.seed)
    vary = data.get("vary", {})
    r.fail_if(not isinstance(vary, dict) or not vary, "vary", "must be a non-empty table of [vary.<gain>] sections")
    axes = tuple(_axis(r, name, v, d.kind, study.controller().impedance) for name, v in vary.items())
    grid, missing = d.kind == "grid", [ax.name for ax in axes if ax.points is None and d.points is None]
    r.fail_if(grid and d.n is not None, "design.n", "does not apply to a grid (its size is the product of the points)")
    r.fail_if(grid and bool(missing), "design.points",
              f"is required for the grid axes {missing} (or give vary.<gain>.points)")
    r.fail_if(not grid and d.n is None, "design.n", f"is required for a {d.kind} design (number of gain sets)")
    r.fail_if(not grid and d.points is not None, "design.points", f"applies only to kind = 'grid', not '{d.kind}'")
    return dataclasses.replace(d, axes=axes)


def _models(r: TableReader, data: dict, study: Study) -> ModelVariants:
    m = r.read(ModelVariants, data.get("models"), "models", apply_to="real" if study.nric else "nominal")
    r.fail_if(m.apply_to == "real" and not study.nric, "models.apply_to",
              "= 'real' needs study.nric = true (without NRIC the real plant is not simulated)")
    return m


def _tune(r: TableReader, data: dict, study: Study) -> TuneSettings:
    s, cc = r.read(TuneSettings, data.get("tune"), "tune"), study.controller()
    r.fail_if("f_cut" in s.params and cc.saturation == "none", "tune.params",
              f"includes f_cut but mode '{study.mode}' has no spring-force saturation")
    r.fail_if(bool({"b0", "a"} & set(s.params)) and not cc.joint_damping, "tune.params",
              f"includes b0/a but mode '{study.mode}' has no selective joint damping")
    r.fail_if(s.line_search_paths != "batch" and not s.line_search, "tune.line_search_paths",
              f"{s.line_search_paths!r} needs tune.line_search >= 1 (trials to judge)")
    r.fail_if(s.line_search_keep_inside and not s.line_search, "tune.line_search_keep_inside",
              "needs tune.line_search >= 1 (trials to judge)")
    r.fail_if(s.descent == "common" and not s.tail_fraction > 0, "tune.descent",
              '"common" descends the tracking term and the tail together: it needs tune.tail_fraction > 0')
    return s


def parse_study_config(data: dict[str, Any], source: str = "<dict>",
                       base_dir: str | Path | None = None) -> SweepConfig | TuneConfig:
    """Validate a parsed TOML document; relative file paths resolve against `base_dir`.

    Args:
      data: the parsed document (a dict).
      source: its name in messages.
      base_dir: folder for relative paths (default: the working directory).
    Returns:
      The `SweepConfig` or `TuneConfig`.
    Raises:
      ValueError: (one line, naming the source and field) for an invalid document.
    """
    r = TableReader(source, Path(base_dir) if base_dir is not None else Path.cwd())
    if not isinstance(data, dict):
        raise ValueError(f"study config {source}: expected a table at top level")
    is_tune = "tune" in data
    tables = ("study", "base", "limits") + (("tune", "train", "holdout") if is_tune else
                                            ("design", "vary", "trajectories", "models", "sweep"))
    r.fail_if(is_tune and ("design" in data or "vary" in data), "tune",
              "cannot be combined with [design]/[vary]: a file is either a sweep or a tuning study")
    r.fail_if(not is_tune and "design" not in data, "design", "is required (a sweep), or give [tune] (a tuning study)")
    for k in data:
        r.fail_if(k not in tables, k, f"is unknown (expected one of: {', '.join(tables)})")
    study = _study(r, data)
    base, limits = _base(r, data, study), _limits(r, data, study)
    if is_tune:
        for k in ("train", "holdout"):
            r.fail_if(k not in data, k, "is required: the trajectories to train on / to judge on")
        return TuneConfig(study, base, limits, _tune(r, data, study),
                          _trajectories(r, data, "train", study.seed, study, payload=True),
                          _trajectories(r, data, "holdout", study.seed + 1, study, payload=True), source)
    r.fail_if("trajectories" not in data, "trajectories", "is required")
    sweep = r.table(data.get("sweep"), "sweep", ("batch_size", "vector_width"))
    return r.read(SweepConfig, sweep, "sweep", allowed=("batch_size", "vector_width"), study=study,
                  base=base, limits=limits, design=_design(r, data, study),
                  trajectories=_trajectories(r, data, "trajectories", study.seed, study),
                  models=_models(r, data, study), source=source)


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
    if isinstance(config, (str, Path)):
        config = load_study_config(config)
    elif isinstance(config, dict):
        config = parse_study_config(config)
    if getattr(config, "kind", None) != kind:
        raise ValueError(f"expected a {kind} study config, got {type(config).__name__}")
    return config
