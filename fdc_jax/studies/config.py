"""Study configurations: the schema of a TOML study file, as frozen dataclasses.

A sweep file has `[design]` and `[vary.<gain>]` tables; a tuning file has `[tune]`, `[train]` and
`[holdout]`. Both share `[study]`, `[base]` (the gains not varied; `control.gains.paper()` by default)
and `[limits]` (eq. (3); eq. (24) by default). Each field is declared once, with its type, unit and
bounds (`Positive`, a `Literal`, a mode enum of `fdc_jax.control.config`); `config_reader` validates a
file against these annotations with pydantic, before any tracing.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from pathlib import Path
from typing import Annotated, Literal, get_args

import numpy as np
from pydantic import AfterValidator, AllowInfNan, BeforeValidator, Field, Strict

from fdc_jax.control.config import ControllerConfig, DT, Governor, JERK_TIME, ModeName, Saturation, mode
from fdc_jax.control.gains import F_CUT_DEFAULT, Gains, make_gains, PAPER_K, TASK_DIM
from fdc_jax.control.limits import PAPER_QD_MAX_DEG, PAPER_QDD_MAX_DEG, Limits, make_limits
from fdc_jax.model.terms import Backend
from fdc_jax.studies.table_reader import Say, fail, per_joint, resolve_path, rule

Variable = Literal["k_scale", "damping_ratio", "b0", "a", "f_cut", "ka_scale", "kp_scale", "ki_scale"]
Tunable = Literal["f_cut", "b0", "a", "k_scale", "damping_ratio"]
DesignKind = Literal["grid", "uniform", "sobol"]
Scale = Literal["linear", "log"]
BuiltinPath = Literal["wrist", "elbow", "shoulder"]
DType = Literal["float32", "float64"]
Constraint = Literal["penalty", "augmented_lagrangian"]
Aggregate = Literal["mean", "max", "per_path"]  # how the training paths' constraints combine
Tracking = Literal["ratio", "log"]  # tracking term per path: error / ref, or log(error / ref) (scale-free)
Schedule = Literal["constant", "cosine", "warmup_cosine"]  # adam's step size over the run (studies.tune._optimizer)
LineSearchPaths = Literal["batch", "next"]  # which paths judge a line search's trials (studies.tune.make_step)
Descent = Literal["joint", "common"]  # a step down L, or down the tracking term and the tail together (studies.tune)
GradientSaturation = Literal["smooth", "exact"]  # what the gradient flows through: a smooth surrogate, or the judged
VARIABLES, TUNABLE, DESIGNS, SCALES = get_args(Variable), get_args(Tunable), get_args(DesignKind), get_args(Scale)
BUILTIN_PATHS, DTYPES, CONSTRAINTS, DESCENTS = (get_args(t) for t in (BuiltinPath, DType, Constraint, Descent))
AGGREGATES, TRACKINGS, SCHEDULES = get_args(Aggregate), get_args(Tracking), get_args(Schedule)
LINE_SEARCH_PATHS, GRADIENT_SATURATIONS = get_args(LineSearchPaths), get_args(GradientSaturation)
_NONNEGATIVE = ("b0",)  # may be 0; every other variable must stay > 0

# The field types of a TOML file: strict (no "1" for 1, no 1 for true), finite, bounded.
Real = Annotated[float, Strict(), AllowInfNan(False)]
Positive = Annotated[Real, Field(gt=0)]
NonNegative = Annotated[Real, Field(ge=0)]
Int = Annotated[int, Strict()]
PositiveInt = Annotated[Int, Field(gt=0)]
Seed = Annotated[Int, Field(ge=0)]
Points = Annotated[Int, Field(ge=2)]  # grid points on an axis
Flag = Annotated[bool, Strict()]
Text = Annotated[str, Strict()]
File = Annotated[Text, BeforeValidator(resolve_path), Say("must be a file path (a non-empty string)")]  # relative
# to the config's folder
Auto = BeforeValidator(lambda v: None if v == "auto" else v)  # "auto": None, the library's choice
TaskVector = Annotated[tuple[Positive, ...], BeforeValidator(per_joint(TASK_DIM))]  # (6,), or one number for all
JointLimits = Annotated[tuple[Positive, ...], BeforeValidator(per_joint())]  # (nv,), or one number
JointGains = Annotated[tuple[NonNegative, ...], BeforeValidator(per_joint())]  # (nv,), or one number


def _existing(f: str) -> str:
    try:
        present = Path(f).is_file()
    except OSError as exc:
        fail(f"is not a usable path: {f!r} ({exc})")
    return f if present else fail(f"names a missing file: {f}")


@dataclasses.dataclass(frozen=True)
class Study:
    """What is simulated: controller mode, timing, precision and models."""

    name: Text = "study"
    seed: Seed = 0  # seeds the design and the random trajectories unless they give their own
    mode: ModeName = ModeName.JD_CFS  # fdc_jax.control.config.mode name
    saturation: Saturation | None = None  # overrides the mode's spring-force saturation
    governor: Governor = Governor.NONE  # ours: eq. (3) imposed on the nominal acceleration (control.governor)
    margin: Positive = ControllerConfig.margin  # governor, constraint saturations: margin x eq. (3) (not tune.margin)
    jerk_time: Positive = JERK_TIME  # [s] governor "jerk": ramp time of an acceleration to its limit
    nric: Flag = False  # judge the real plant driven through NRIC (eq. 6)
    dt: Positive = DT  # [s] control period
    duration: Positive = 10.0  # [s] trajectory length
    dtype: DType = "float64"
    backend: Backend = Backend.AUTO
    nominal_model: File | None = None  # MJCF or URDF path; None: models/indy7.xml
    real_model: File | None = None  # None: models/indy7_real.xml for the Indy7, else derived (model.real_plant)
    site: Text = "tcp"  # end effector: a site, or a body / URDF link of the nominal (and real) model
    nv: Annotated[Int, BeforeValidator(lambda v: fail("is read from the nominal model, not given"))] = 6  # joints
    # of the nominal model (read from it; sizes [limits] and [base] Ka, Kp, Ki)

    def controller(self, **overrides) -> ControllerConfig:
        """The static controller configuration of this study."""
        fields = {"dt": self.dt, "backend": self.backend, "nric": self.nric}
        if self.saturation is not None:
            fields["saturation"] = self.saturation
        if self.governor != "none":
            fields["governor"] = self.governor
        fields.update(margin=self.margin, jerk_time=self.jerk_time)
        return mode(self.mode, **{**fields, **overrides})


@dataclasses.dataclass(frozen=True)
class LimitSpec:
    """Eq. (3) limits in degrees (eq. (24) by default)."""

    qd_max_deg: JointLimits = PAPER_QD_MAX_DEG  # (nv,) [deg/s]
    qdd_max_deg: JointLimits = PAPER_QDD_MAX_DEG  # (nv,) [deg/s^2]

    def limits(self) -> Limits:
        return make_limits(self.qd_max_deg, self.qdd_max_deg)


@dataclasses.dataclass(frozen=True)
class BaseGains:
    """Arguments of `make_gains` for the gains a study does not vary (eqs. (23), (25) by default)."""

    K: TaskVector = tuple(float(k) for k in PAPER_K)  # (6,) [N/m] x3, [N m/rad] x3
    D: TaskVector | None = None  # (6,) [N s/m] x3, [N m s/rad] x3; or damping_ratio
    damping_ratio: Positive | None = 30.0  # r of D = r dt K
    b0: NonNegative = 50.0  # [N m s/rad]
    a: Positive = 1 / 25  # [m^3]
    f_cut: Positive = F_CUT_DEFAULT  # [N]
    Ka: JointGains = (400.0,) * 4 + (600.0,) * 2  # [N m s/rad]
    Kp: JointGains = (10.0,) * 4 + (20.0,) * 2  # [1/s]
    Ki: JointGains = (8.0,) * 6  # [1/s^2]

    def gains(self, dt: float = DT, impedance: str = "spd") -> Gains:
        return make_gains(self.K, self.D, damping_ratio=None if self.D is not None else self.damping_ratio,
                          b0=self.b0, a=self.a, f_cut=self.f_cut, Ka=self.Ka, Kp=self.Kp, Ki=self.Ki,
                          dt=dt, impedance=impedance, nv=len(self.Ka))


@dataclasses.dataclass(frozen=True)
class Axis:
    """One varied gain: values from lo to hi on a linear or logarithmic scale."""

    name: Variable
    lo: Real
    hi: Real
    scale: Scale = "linear"
    points: Points | None = None  # grid points on this axis (None: design.points)

    def values(self, u: np.ndarray) -> np.ndarray:
        """Map unit-interval coordinates u to gain values."""
        if self.scale == "log":
            return np.exp(np.log(self.lo) + u * (np.log(self.hi) - np.log(self.lo)))
        return self.lo + u * (self.hi - self.lo)


@dataclasses.dataclass(frozen=True)
class Design:
    """How the gain sets are drawn: a full grid, uniform random or scrambled Sobol points."""

    kind: DesignKind
    axes: tuple[Axis, ...]
    n: PositiveInt | None = None  # number of gain sets (uniform, sobol)
    points: Points | None = None  # default grid points per axis
    seed: Seed = 0

    @property
    def size(self) -> int:
        if self.kind == "grid":
            return int(np.prod([ax.points or self.points for ax in self.axes]))
        return int(self.n)


@dataclasses.dataclass(frozen=True)
class TrajectorySpec:
    """Which trajectories: built-in singular paths, .npz files, random singular paths."""

    builtin: Annotated[tuple[BuiltinPath, ...], Say(f"must be a list of {', '.join(BUILTIN_PATHS)}"),
                       rule(lambda v: len(set(v)) == len(v), "lists a path twice: {}")] = ()
    files: Annotated[tuple[Annotated[File, AfterValidator(_existing)], ...],
                     Say("must be a list of file paths")] = ()  # absolute paths
    random_n: Annotated[PositiveInt, Field(description="number of random singular paths")] = 0
    random_seed: Seed = 0  # of the random paths, and of the payload draw
    payload_kg: Annotated[tuple[NonNegative, ...], rule(lambda v: len(v) == 2 and v[0] <= v[1], "must be "
                          "[lo, hi] with 0 <= lo <= hi [kg], got {}")] | None = None  # real plant's, uniform per path

    @property
    def count(self) -> int:
        return len(self.builtin) + len(self.files) + self.random_n


@dataclasses.dataclass(frozen=True)
class ModelVariants:
    """Model variants, every combination of payload and inertia scale, applied to one model."""

    apply_to: Literal["nominal", "real"] = "nominal"  # the real one needs study.nric
    payload_kg: Annotated[tuple[NonNegative, ...], Field(min_length=1)] = ()  # () keeps the model's payload
    inertia_scale: Annotated[tuple[Positive, ...], Field(min_length=1)] = ()  # () keeps 1; scales link masses,
    # inertias, armature

    def table(self) -> list[tuple[float, float]]:
        """(payload [kg] or NaN for the model's own, inertia scale) for each variant."""
        return [(p, s) for p in (self.payload_kg or (math.nan,)) for s in (self.inertia_scale or (1.0,))]


class _Hashed:
    def to_dict(self) -> dict:
        return _to_dict(self)

    def hash(self) -> str:
        return config_hash(self)


@dataclasses.dataclass(frozen=True)
class SweepConfig(_Hashed):
    """A gain sweep: design x trajectories x model variants."""

    study: Study
    base: BaseGains
    limits: LimitSpec
    design: Design
    trajectories: TrajectorySpec
    models: ModelVariants
    batch_size: Annotated[PositiveInt | None, Auto] = None  # rows per batch (and per part file); None: the
    # most that fit in memory
    vector_width: PositiveInt | None = None  # rows vmapped together per device; None: the device's share
    source: str = "<dict>"

    kind = "sweep"


@dataclasses.dataclass(frozen=True)
class TuneSettings:
    """Gradient tuning of log-parameters against the tracking loss and eq. (3)."""

    params: Annotated[tuple[Tunable, ...], Field(min_length=1), Say(f"must be a non-empty list of "
                      f"{', '.join(TUNABLE)}"), rule(lambda v: len(set(v)) == len(v), "lists a parameter twice: {}")
                      ] = ("f_cut", "b0", "a")  # in log space
    learning_rate: Positive = 0.05  # adam, on log-parameters
    epochs: PositiveInt = 20
    batch_size: PositiveInt = 4  # training trajectories per gradient step
    chunk: PositiveInt = 100  # [steps] checkpointed segment of the rollout
    constraint: Constraint = "augmented_lagrangian"
    penalty: Positive = 10.0  # [1/s] fixed weight mu, or the initial rho of the augmented Lagrangian
    rho_growth: Annotated[Real, Field(ge=1)] = 2.0  # rho *= growth when an epoch's violation fell by less than 4x
    rho_max: Positive = 1e4  # [1/s]
    margin: Annotated[Real, Field(ge=0, lt=1, description="limits shrink to (1 - margin) x eq. (3)")] = 0.0
    # the peak ratios are measured against (1 - margin) x eq. (3); the controller keeps eq. (3)
    pos_ref_mm: Annotated[Positive | None, Auto] = None  # [mm] tracking normalisation; None: the base gains' value
    rot_ref_deg: Annotated[Positive | None, Auto] = None  # [deg]
    sharpness: Annotated[Real, Field(ge=1)] = 8.0  # n of the smooth saturation used for gradients
    aggregate: Aggregate = "mean"  # paths' constraints: mean, max (smooth max) or per_path (own multiplier)
    temperature: Positive = 20.0  # of the smooth maximum over paths (aggregate = "max")
    tracking: Tracking = "ratio"  # "ratio": e / ref; "log": log(e / ref), every path's relative change counts alike
    checkpoint_every: PositiveInt = 1  # [steps] between checkpoints (--resume continues from the last)
    schedule: Schedule = "constant"  # "cosine": the step size decays to 0 over the run, so the last iterate
    # settles; "warmup_cosine": it first rises from 0 over WARMUP_FRACTION of the run (for warm starts)
    gradient_saturation: GradientSaturation = "smooth"  # "exact": train through the study's own saturation
    line_search: Seed = 0  # k > 0: each step takes the best of 1, 1/2, ..., 2^-(k-1) of adam's update, or none
    line_search_paths: LineSearchPaths = "batch"  # the trials judged on the step's own paths, or the next step's
    line_search_keep_inside: Flag = False  # a trial may not have more paths outside the limits than the start
    data_seed: Seed | None = None  # of the data order (which paths each step sees); None: study.seed
    clip_norm: Positive | None = None  # the gradient's global norm is clipped to this before adam; None: not
    tail_fraction: Annotated[Real, Field(ge=0, le=1, description="the share of paths in the tail")] = 0.0
    # alpha > 0: + penalty x (CVaR_alpha of the peak ratios - tail_target)+ (tune.py)
    tail_target: Positive = 1.0  # the CVaR of the members' peak ratios that costs nothing
    descent: Descent = "joint"  # "common": each step lowers the tracking term and the tail CVaR together


@dataclasses.dataclass(frozen=True)
class TuneConfig(_Hashed):
    """A tuning study: optimise on `train`, judge on `holdout`."""

    study: Study
    base: BaseGains
    limits: LimitSpec
    tune: TuneSettings
    train: TrajectorySpec
    holdout: TrajectorySpec
    source: str = "<dict>"

    kind = "tune"


# Fields added after studies were first saved: left out of the hash at their default, so that a
# sweep or tuning run started before they existed still resumes.
_LATER_DEFAULTS = {"study": {"governor": "none", "margin": Study.margin, "jerk_time": JERK_TIME},
                   "tune": {"tracking": "ratio", "schedule": "constant", "gradient_saturation": "smooth",
                            "line_search": 0, "line_search_paths": "batch",
                            "line_search_keep_inside": False, "data_seed": None,
                            "clip_norm": None, "tail_fraction": 0.0, "tail_target": 1.0,
                            "descent": "joint"},
                   **{k: {"payload_kg": None} for k in ("train", "holdout", "trajectories")}}


def _to_dict(cfg) -> dict:
    d = dataclasses.asdict(cfg)
    d.pop("source", None)
    for table, fields in _LATER_DEFAULTS.items():
        for key, default in fields.items():
            if isinstance(d.get(table), dict) and d[table].get(key) == default:
                d[table].pop(key)
    return d


def config_hash(cfg, extra: str = "") -> str:
    """16 hex digits of sha256 over the canonical JSON of `cfg` and then `extra` (the source path
    excluded; the fields of `_LATER_DEFAULTS` left out while at their defaults)."""
    text = json.dumps(_to_dict(cfg), sort_keys=True, default=str) + extra
    return hashlib.sha256(text.encode()).hexdigest()[:16]



