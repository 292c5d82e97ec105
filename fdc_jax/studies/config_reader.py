"""Reading study configs (TOML or dicts) into the frozen dataclasses of `fdc_jax.studies.config`."""

from __future__ import annotations

import dataclasses
import tomllib
from pathlib import Path
from typing import Any

from fdc_jax.control.config import DT, GOVERNORS, JERK_TIME, MODES, SATURATIONS
from fdc_jax.control.gains import TASK_DIM, nric_defaults
from fdc_jax.control.limits import read_limits_deg
from fdc_jax.model.robot import NOMINAL_MODEL, chain_nv
from fdc_jax.studies.config import AGGREGATES, Axis, BUILTIN_PATHS, BaseGains, CONSTRAINTS, DESCENTS, DESIGNS, DTYPES, GRADIENT_SATURATIONS, LINE_SEARCH_PATHS, SCHEDULES, Design, LimitSpec, ModelVariants, SCALES, Study, SweepConfig, TRACKINGS, TUNABLE, TrajectorySpec, TuneConfig, TuneSettings, VARIABLES, _NONNEGATIVE
from fdc_jax.studies.table_reader import TableReader


def _study(r: TableReader, data: dict) -> Study:
    keys = [f.name for f in dataclasses.fields(Study)]
    t = r.table(data.get("study"), "study", keys)
    s = Study(
        name=r.string(t, "study", "name", Study.name),
        seed=r.number(t, "study", "seed", 0, integer=True, nonnegative=True),
        mode=r.string(t, "study", "mode", Study.mode, MODES),
        saturation=r.string(t, "study", "saturation", None, SATURATIONS),
        governor=r.string(t, "study", "governor", "none", GOVERNORS),
        margin=r.number(t, "study", "margin", Study.margin, positive=True),
        jerk_time=r.number(t, "study", "jerk_time", JERK_TIME, positive=True),
        nric=r.boolean(t, "study", "nric", False),
        dt=r.number(t, "study", "dt", DT, positive=True),
        duration=r.number(t, "study", "duration", Study.duration, positive=True),
        dtype=r.string(t, "study", "dtype", Study.dtype, DTYPES),
        backend=r.string(t, "study", "backend", "auto", ("auto", "chain", "mjx")),
        nominal_model=r.path("study.nominal_model", t["nominal_model"]) if "nominal_model" in t else None,
        real_model=r.path("study.real_model", t["real_model"]) if "real_model" in t else None,
        site=r.string(t, "study", "site", Study.site))
    if s.nominal_model is not None or s.site != Study.site:
        try:
            nv = chain_nv(s.nominal_model or NOMINAL_MODEL, s.site)
        except ValueError as exc:
            r.fail("study.nominal_model" if s.nominal_model else "study.site", f"is not a usable arm: {exc}")
        if nv < TASK_DIM:
            r.fail("study.nominal_model", f"has {nv} hinge joints; a 6-D task needs at least 6")
        s = dataclasses.replace(s, nv=nv)
    if "nv" in t:
        r.fail("study.nv", "is read from the nominal model, not given")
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
    path = r.path("limits.file", t["file"]) if "file" in t else None
    if not t and study.nominal_model is not None:
        beside = Path(study.nominal_model).with_name(Path(study.nominal_model).stem + "_limits.json")
        path = str(beside) if beside.is_file() else None
        if path is None and study.nv != len(LimitSpec.qd_max_deg):
            r.fail("limits", f"is required for a {study.nv}-joint arm (qd_max_deg, qdd_max_deg or file)")
    if path is not None:
        try:
            qd, qdd = read_limits_deg(path, study.nv)
        except ValueError as exc:
            r.fail("limits.file", str(exc))
        return LimitSpec(qd, qdd)
    return LimitSpec(qd_max_deg=r.vector(t, "limits", "qd_max_deg", LimitSpec.qd_max_deg, n=study.nv, positive=True),
                     qdd_max_deg=r.vector(t, "limits", "qdd_max_deg", LimitSpec.qdd_max_deg, n=study.nv,
                                          positive=True))


def _base(r: TableReader, data: dict, study: Study) -> BaseGains:
    keys = [f.name for f in dataclasses.fields(BaseGains)]
    t = r.table(data.get("base"), "base", keys)
    if "D" in t and "damping_ratio" in t:
        r.fail("base.D", "and 'base.damping_ratio' are exclusive: give one")
    d = BaseGains()
    if study.nv != len(d.Ka):
        ka, kp, ki = nric_defaults(study.nv)
        d = dataclasses.replace(d, Ka=ka, Kp=kp, Ki=(ki,) * study.nv)
    b = BaseGains(
        K=r.vector(t, "base", "K", d.K, positive=True),
        D=r.vector(t, "base", "D", None, positive=True),
        damping_ratio=None if "D" in t else r.number(t, "base", "damping_ratio", d.damping_ratio, positive=True),
        b0=r.number(t, "base", "b0", d.b0, nonnegative=True),
        a=r.number(t, "base", "a", d.a, positive=True),
        f_cut=r.number(t, "base", "f_cut", d.f_cut, positive=True),
        Ka=r.vector(t, "base", "Ka", d.Ka, n=study.nv, nonnegative=True),
        Kp=r.vector(t, "base", "Kp", d.Kp, n=study.nv, nonnegative=True),
        Ki=r.vector(t, "base", "Ki", d.Ki, n=study.nv, nonnegative=True))
    try:
        b.gains(study.dt, study.controller().impedance)
    except ValueError as exc:
        r.fail("base", f"gives invalid gains: {exc}")
    return b


def _trajectories(r: TableReader, data: dict, key: str, seed: int, study: Study | None = None,
                  payload: bool = False) -> TrajectorySpec:
    t = r.table(data.get(key), key, ("builtin", "files", "random") + (("payload_kg",) if payload else ()))
    builtin = t.get("builtin", [])
    if not isinstance(builtin, list) or any(b not in BUILTIN_PATHS for b in builtin):
        r.fail(f"{key}.builtin", f"must be a list of {', '.join(BUILTIN_PATHS)}, got {builtin!r}")
    if len(set(builtin)) != len(builtin):
        r.fail(f"{key}.builtin", f"lists a path twice: {builtin!r}")
    files = t.get("files", [])
    if not isinstance(files, list) or any(not isinstance(f, str) for f in files):
        r.fail(f"{key}.files", f"must be a list of file paths, got {files!r}")
    files = tuple(r.path(f"{key}.files", f) for f in files)
    for f in files:
        try:
            present = Path(f).is_file()
        except OSError as exc:
            r.fail(f"{key}.files", f"is not a usable path: {f!r} ({exc})")
        if not present:
            r.fail(f"{key}.files", f"names a missing file: {f}")
    n, rseed = 0, seed
    if "random" in t:
        rt = r.table(t["random"], f"{key}.random", ("n", "seed"))
        n = r.number(rt, f"{key}.random", "n", 0, integer=True, positive=True)
        rseed = r.number(rt, f"{key}.random", "seed", seed, integer=True, nonnegative=True)
        if "n" not in rt:
            r.fail(f"{key}.random.n", "is required (number of random singular paths)")
    if study is not None and study.nv != TASK_DIM and (builtin or n):
        r.fail(key, f"builtin and random paths are built on the Indy7's 6-joint singular postures; give "
               f"files for the {study.nv}-joint arm")
    kg = r.vector(t, key, "payload_kg", None, n=None, nonnegative=True)
    if kg is not None:
        if len(kg) != 2 or not kg[0] <= kg[1]:
            r.fail(f"{key}.payload_kg", f"must be [lo, hi] with 0 <= lo <= hi [kg], got {list(kg)}")
        if study is not None and not study.nric:
            r.fail(f"{key}.payload_kg", "needs study.nric = true (the payload is the real plant's)")
        kg = (float(kg[0]), float(kg[1]))
    spec = TrajectorySpec(tuple(builtin), files, n, rseed, kg)
    if spec.count == 0:
        r.fail(key, "selects no trajectory: give builtin, files or random")
    return spec


def _axis(r: TableReader, name: str, t, design_kind: str, impedance: str) -> Axis:
    key = f"vary.{name}"
    if name not in VARIABLES:
        r.fail(key, f"is not a gain that can vary (expected one of: {', '.join(VARIABLES)})")
    t = r.table(t, key, ("range", "scale", "points"))
    if "range" not in t:
        r.fail(f"{key}.range", "is required: [lo, hi]")
    rng = r.vector(t, key, "range", None, n=None)
    if len(rng) != 2:
        r.fail(f"{key}.range", f"must be [lo, hi], got {list(rng)}")
    lo, hi = rng
    if not lo < hi:
        r.fail(f"{key}.range", f"must have lo < hi, got {list(rng)}")
    scale = r.string(t, key, "scale", "linear", SCALES)
    if lo < 0 or (lo == 0 and (name not in _NONNEGATIVE or scale == "log")):
        r.fail(f"{key}.range", f"must be {'>= 0' if name in _NONNEGATIVE and scale == 'linear' else '> 0'}, "
               f"got {list(rng)}")
    if name == "damping_ratio" and impedance == "spd" and lo <= 1:
        r.fail(f"{key}.range", f"must have lo > 1 for the stable PD (D > dt K), got {list(rng)}")
    points = r.number(t, key, "points", None, integer=True)
    if points is not None:
        if design_kind != "grid":
            r.fail(f"{key}.points", f"applies only to design.kind = 'grid', not '{design_kind}'")
        if points < 2:
            r.fail(f"{key}.points", f"must be >= 2, got {points}")
    return Axis(name, lo, hi, scale, points)


def _design(r: TableReader, data: dict, study: Study) -> Design:
    t = r.table(data.get("design"), "design", ("kind", "n", "points", "seed"))
    if "kind" not in t:
        r.fail("design.kind", f"is required: one of {', '.join(DESIGNS)}")
    kind = r.string(t, "design", "kind", None, DESIGNS)
    vary = data.get("vary", {})
    if not isinstance(vary, dict) or not vary:
        r.fail("vary", "must be a non-empty table of [vary.<gain>] sections")
    axes = tuple(_axis(r, name, v, kind, study.controller().impedance) for name, v in vary.items())
    n = r.number(t, "design", "n", None, integer=True, positive=True)
    points = r.number(t, "design", "points", None, integer=True)
    if kind == "grid":
        if n is not None:
            r.fail("design.n", "does not apply to a grid (its size is the product of the points)")
        if points is not None and points < 2:
            r.fail("design.points", f"must be >= 2, got {points}")
        missing = [ax.name for ax in axes if ax.points is None and points is None]
        if missing:
            r.fail("design.points", f"is required for the grid axes {missing} (or give vary.<gain>.points)")
    else:
        if n is None:
            r.fail("design.n", f"is required for a {kind} design (number of gain sets)")
        if points is not None:
            r.fail("design.points", f"applies only to kind = 'grid', not '{kind}'")
    seed = r.number(t, "design", "seed", study.seed, integer=True, nonnegative=True)
    return Design(kind, axes, n, points, seed)


def _models(r: TableReader, data: dict, study: Study) -> ModelVariants:
    t = r.table(data.get("models"), "models", ("apply_to", "payload_kg", "inertia_scale"))
    default_target = "real" if study.nric else "nominal"
    m = ModelVariants(
        apply_to=r.string(t, "models", "apply_to", default_target, ("nominal", "real")),
        payload_kg=r.vector(t, "models", "payload_kg", (), n=None, nonempty=True, nonnegative=True),
        inertia_scale=r.vector(t, "models", "inertia_scale", (), n=None, nonempty=True, positive=True))
    if m.apply_to == "real" and not study.nric:
        r.fail("models.apply_to", "= 'real' needs study.nric = true (without NRIC the real plant is not simulated)")
    return m


def _tune(r: TableReader, data: dict, study: Study) -> TuneSettings:
    keys = [f.name for f in dataclasses.fields(TuneSettings)]
    t = r.table(data.get("tune"), "tune", keys)
    d = TuneSettings()
    params = t.get("params", list(d.params))
    if not isinstance(params, list) or not params or any(p not in TUNABLE for p in params):
        r.fail("tune.params", f"must be a non-empty list of {', '.join(TUNABLE)}, got {params!r}")
    if len(set(params)) != len(params):
        r.fail("tune.params", f"lists a parameter twice: {params!r}")
    cc = study.controller()
    if "f_cut" in params and cc.saturation == "none":
        r.fail("tune.params", f"includes f_cut but mode '{study.mode}' has no spring-force saturation")
    if {"b0", "a"} & set(params) and not cc.joint_damping:
        r.fail("tune.params", f"includes b0/a but mode '{study.mode}' has no selective joint damping")
    s = TuneSettings(
        params=tuple(params),
        learning_rate=r.number(t, "tune", "learning_rate", d.learning_rate, positive=True),
        epochs=r.number(t, "tune", "epochs", d.epochs, integer=True, positive=True),
        batch_size=r.number(t, "tune", "batch_size", d.batch_size, integer=True, positive=True),
        chunk=r.number(t, "tune", "chunk", d.chunk, integer=True, positive=True),
        constraint=r.string(t, "tune", "constraint", d.constraint, CONSTRAINTS),
        penalty=r.number(t, "tune", "penalty", d.penalty, positive=True),
        rho_growth=r.number(t, "tune", "rho_growth", d.rho_growth, positive=True),
        rho_max=r.number(t, "tune", "rho_max", d.rho_max, positive=True),
        margin=r.number(t, "tune", "margin", d.margin, nonnegative=True),
        pos_ref_mm=r.number(t, "tune", "pos_ref_mm", None, positive=True, allow_none=True),
        rot_ref_deg=r.number(t, "tune", "rot_ref_deg", None, positive=True, allow_none=True),
        sharpness=r.number(t, "tune", "sharpness", d.sharpness),
        aggregate=r.string(t, "tune", "aggregate", d.aggregate, AGGREGATES),
        temperature=r.number(t, "tune", "temperature", d.temperature, positive=True),
        tracking=r.string(t, "tune", "tracking", d.tracking, TRACKINGS),
        schedule=r.string(t, "tune", "schedule", d.schedule, SCHEDULES),
        gradient_saturation=r.string(t, "tune", "gradient_saturation", d.gradient_saturation, GRADIENT_SATURATIONS),
        line_search=r.number(t, "tune", "line_search", d.line_search, integer=True, nonnegative=True),
        line_search_paths=r.string(t, "tune", "line_search_paths", d.line_search_paths, LINE_SEARCH_PATHS),
        line_search_keep_inside=r.boolean(t, "tune", "line_search_keep_inside", d.line_search_keep_inside),
        data_seed=r.number(t, "tune", "data_seed", None, integer=True, nonnegative=True),
        clip_norm=r.number(t, "tune", "clip_norm", None, positive=True),
        tail_fraction=r.number(t, "tune", "tail_fraction", d.tail_fraction, nonnegative=True),
        tail_target=r.number(t, "tune", "tail_target", d.tail_target, positive=True),
        descent=r.string(t, "tune", "descent", d.descent, DESCENTS),
        checkpoint_every=r.number(t, "tune", "checkpoint_every", d.checkpoint_every, integer=True, positive=True))
    for key, low in (("rho_growth", 1), ("sharpness", 1)):
        if getattr(s, key) < low:
            r.fail(f"tune.{key}", f"must be >= {low}, got {getattr(s, key)}")
    if s.line_search_paths != "batch" and not s.line_search:
        r.fail("tune.line_search_paths", f"{s.line_search_paths!r} needs tune.line_search >= 1 (trials to judge)")
    if s.line_search_keep_inside and not s.line_search:
        r.fail("tune.line_search_keep_inside", "needs tune.line_search >= 1 (trials to judge)")
    if s.tail_fraction > 1:
        r.fail("tune.tail_fraction", f"must be in [0, 1] (the share of paths in the tail), got {s.tail_fraction}")
    if s.descent == "common" and not s.tail_fraction > 0:
        r.fail("tune.descent", '"common" descends the tracking term and the tail together: it needs tune.tail_fraction > 0')
    if s.margin >= 1:
        r.fail("tune.margin", f"must be < 1 (limits shrink to (1 - margin) x eq. (3)), got {s.margin}")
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
    sw = r.table(data.get("sweep"), "sweep", ("batch_size", "vector_width"))
    return SweepConfig(study, base, limits, _design(r, data, study),
                       _trajectories(r, data, "trajectories", study.seed, study), _models(r, data, study),
                       r.number(sw, "sweep", "batch_size", None, integer=True, positive=True, allow_none=True),
                       r.number(sw, "sweep", "vector_width", None, integer=True, positive=True), source)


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
