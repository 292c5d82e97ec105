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

from fdc_jax.control.gains import TASK_DIM, nric_defaults
from fdc_jax.control.limits import read_limits_deg
from fdc_jax.model.robot import NOMINAL_MODEL, chain_nv
from fdc_jax.studies.config import Axis, BaseGains, DESIGNS, Design, File, LimitSpec, ModelVariants, Points, Real, Scale, Study, SweepConfig, TrajectorySpec, TuneConfig, TuneSettings, VARIABLES, _NONNEGATIVE
from fdc_jax.studies.table_reader import TableReader, rule


@dataclasses.dataclass(frozen=True)
class _Vary:
    """A [vary.<gain>] table as written; read into an `Axis`."""

    range: Annotated[tuple[Real, ...], rule(lambda v: len(v) == 2, "must be [lo, hi], got {}"),
                     rule(lambda v: v[0] < v[1], "must have lo < hi, got {}")]
    scale: Scale = "linear"
    points: Points | None = None


def _study(r: TableReader, data: dict) -> Study:
    t = r.table(data.get("study"), "study", Study)
    if "nv" in t:
        r.fail("study.nv", "is read from the nominal model, not given")
    s = r.read(Study, t, "study")
    if s.nominal_model is not None or s.site != Study.site:
        try:
            nv = chain_nv(s.nominal_model or NOMINAL_MODEL, s.site)
        except ValueError as exc:
            r.fail("study.nominal_model" if s.nominal_model else "study.site", f"is not a usable arm: {exc}")
        if nv < TASK_DIM:
            r.fail("study.nominal_model", f"has {nv} hinge joints; a 6-D task needs at least 6")
        s = dataclasses.replace(s, nv=nv)
    if s.duration < 2 * s.dt:
        r.fail("study.duration", f"must span at least two control periods ({2 * s.dt} s), got {s.duration}")
    try:
        s.controller()
    except ValueError as exc:
        r.fail("study", f"gives an invalid controller: {exc}")
    return s


def _limits(r: TableReader, data: dict, study: Study) -> LimitSpec:
    """[limits]: qd_max_deg, qdd_max_deg (nv values or one), or `file` (a limits JSON, relative to the
    config). Default: eq. (24) for the Indy7; for another arm its <model>_limits.json if there is one."""
    t = r.table(data.get("limits"), "limits", ("qd_max_deg", "qdd_max_deg", "file"))
    if "file" in t and len(t) > 1:
        r.fail("limits.file", "excludes qd_max_deg and qdd_max_deg: give one or the other")
    path = r.value(File, t["file"], "limits.file") if "file" in t else None
    if not t and study.nominal_model is not None:
        beside = Path(study.nominal_model).with_name(Path(study.nominal_model).stem + "_limits.json")
        path = str(beside) if beside.is_file() else None
        if path is None and study.nv != len(LimitSpec.qd_max_deg):
            r.fail("limits", f"is required for a {study.nv}-joint arm (qd_max_deg, qdd_max_deg or file)")
    if path is not None:
        try:
            return LimitSpec(*read_limits_deg(path, study.nv))
        except ValueError as exc:
            r.fail("limits.file", str(exc))
    return r.read(LimitSpec, t, "limits", nv=study.nv)


def _base(r: TableReader, data: dict, study: Study) -> BaseGains:
    t = r.table(data.get("base"), "base", BaseGains)
    if "D" in t and "damping_ratio" in t:
        r.fail("base.D", "and 'base.damping_ratio' are exclusive: give one")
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
    if "random" in t:
        t.update({f"random.{k}": v for k, v in r.table(t["random"], f"{key}.random", ("n", "seed")).items()})
    spec = r.read(TrajectorySpec, {k: v for k, v in t.items() if k != "random"}, key,
                  rename={"random.n": "random_n", "random.seed": "random_seed"}, random_seed=seed)
    if "random" in t and "random.n" not in t:
        r.fail(f"{key}.random.n", "is required (number of random singular paths)")
    if study.nv != TASK_DIM and (spec.builtin or spec.random_n):
        r.fail(key, f"builtin and random paths are built on the Indy7's 6-joint singular postures; give "
               f"files for the {study.nv}-joint arm")
    if spec.payload_kg is not None and not study.nric:
        r.fail(f"{key}.payload_kg", "needs study.nric = true (the payload is the real plant's)")
    if spec.count == 0:
        r.fail(key, "selects no trajectory: give builtin, files or random")
    return spec


def _axis(r: TableReader, name: str, t, design_kind: str, impedance: str) -> Axis:
    key = f"vary.{name}"
    if name not in VARIABLES:
        r.fail(key, f"is not a gain that can vary (expected one of: {', '.join(VARIABLES)})")
    t = r.table(t, key, _Vary)
    if "range" not in t:
        r.fail(f"{key}.range", "is required: [lo, hi]")
    v = r.read(_Vary, t, key)
    (lo, hi), log = v.range, v.scale == "log"
    if lo < 0 or (lo == 0 and (name not in _NONNEGATIVE or log)):
        r.fail(f"{key}.range", f"must be {'> 0' if log or name not in _NONNEGATIVE else '>= 0'}, got {list(v.range)}")
    if name == "damping_ratio" and impedance == "spd" and lo <= 1:
        r.fail(f"{key}.range", f"must have lo > 1 for the stable PD (D > dt K), got {list(v.range)}")
    if v.points is not None and design_kind != "grid":
        r.fail(f"{key}.points", f"applies only to design.kind = 'grid', not '{design_kind}'")
    return Axis(name, lo, hi, v.scale, v.points)


def _design(r: TableReader, data: dict, study: Study) -> Design:
    t = r.table(data.get("design"), "design", ("kind", "n", "points", "seed"))
    if "kind" not in t:
        r.fail("design.kind", f"is required: one of {', '.join(DESIGNS)}")
    d = r.read(Design, t, "design", axes=(), seed=study.seed)
    vary = data.get("vary", {})
    if not isinstance(vary, dict) or not vary:
        r.fail("vary", "must be a non-empty table of [vary.<gain>] sections")
    axes = tuple(_axis(r, name, v, d.kind, study.controller().impedance) for name, v in vary.items())
    if d.kind == "grid":
        if d.n is not None:
            r.fail("design.n", "does not apply to a grid (its size is the product of the points)")
        missing = [ax.name for ax in axes if ax.points is None and d.points is None]
        if missing:
            r.fail("design.points", f"is required for the grid axes {missing} (or give vary.<gain>.points)")
    elif d.n is None:
        r.fail("design.n", f"is required for a {d.kind} design (number of gain sets)")
    elif d.points is not None:
        r.fail("design.points", f"applies only to kind = 'grid', not '{d.kind}'")
    return dataclasses.replace(d, axes=axes)


def _models(r: TableReader, data: dict, study: Study) -> ModelVariants:
    t = r.table(data.get("models"), "models", ModelVariants)
    m = r.read(ModelVariants, t, "models", apply_to="real" if study.nric else "nominal")
    if m.apply_to == "real" and not study.nric:
        r.fail("models.apply_to", "= 'real' needs study.nric = true (without NRIC the real plant is not simulated)")
    return m


def _tune(r: TableReader, data: dict, study: Study) -> TuneSettings:
    s = r.read(TuneSettings, r.table(data.get("tune"), "tune", TuneSettings), "tune")
    cc = study.controller()
    if "f_cut" in s.params and cc.saturation == "none":
        r.fail("tune.params", f"includes f_cut but mode '{study.mode}' has no spring-force saturation")
    if {"b0", "a"} & set(s.params) and not cc.joint_damping:
        r.fail("tune.params", f"includes b0/a but mode '{study.mode}' has no selective joint damping")
    if s.line_search_paths != "batch" and not s.line_search:
        r.fail("tune.line_search_paths", f"{s.line_search_paths!r} needs tune.line_search >= 1 (trials to judge)")
    if s.line_search_keep_inside and not s.line_search:
        r.fail("tune.line_search_keep_inside", "needs tune.line_search >= 1 (trials to judge)")
    if s.descent == "common" and not s.tail_fraction > 0:
        r.fail("tune.descent", '"common" descends the tracking term and the tail together: it needs tune.tail_fraction > 0')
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
    sweep_keys = ("study", "base", "limits", "design", "vary", "trajectories", "models", "sweep")
    tune_keys = ("study", "base", "limits", "tune", "train", "holdout")
    if is_tune and ("design" in data or "vary" in data):
        r.fail("tune", "cannot be combined with [design]/[vary]: a file is either a sweep or a tuning study")
    if not is_tune and "design" not in data:
        r.fail("design", "is required (a sweep), or give [tune] (a tuning study)")
    for k in data:
        if k not in (tune_keys if is_tune else sweep_keys):
            r.fail(k, f"is unknown (expected one of: {', '.join(tune_keys if is_tune else sweep_keys)})")
    study = _study(r, data)
    base, limits = _base(r, data, study), _limits(r, data, study)
    if is_tune:
        for k in ("train", "holdout"):
            if k not in data:
                r.fail(k, "is required: the trajectories to train on / to judge on")
        return TuneConfig(study, base, limits, _tune(r, data, study),
                          _trajectories(r, data, "train", study.seed, study, payload=True),
                          _trajectories(r, data, "holdout", study.seed + 1, study, payload=True), source)
    if "trajectories" not in data:
        r.fail("trajectories", "is required")
    return r.read(SweepConfig, r.table(data.get("sweep"), "sweep", ("batch_size", "vector_width")), "sweep",
                  study=study, base=base, limits=limits, design=_design(r, data, study),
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
