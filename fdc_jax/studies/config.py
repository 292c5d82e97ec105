"""Study configurations: the schema of a TOML study file, as frozen dataclasses.

A sweep has [design] and [vary.<gain>], a tuning study [tune], [train] and [holdout]; both [study], [base], [limits].
Each field is declared once with its type, unit and bounds, which `config_reader` checks with pydantic.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from pathlib import Path
from typing import Annotated, Literal, get_args

import numpy as np
from pydantic import AfterValidator, AllowInfNan, BeforeValidator, Field, Strict, ValidationInfo
from pydantic_core import PydanticCustomError

from fdc_jax.control.config import ControllerConfig, DT, Governor, JERK_TIME, ModeName, Saturation, mode
from fdc_jax.control.gains import F_CUT_DEFAULT, Gains, make_gains, nric_defaults, PAPER_K, TASK_DIM
from fdc_jax.control.limits import PAPER_QD_MAX_DEG, PAPER_QDD_MAX_DEG, Limits, make_limits
from fdc_jax.model.terms import Backend


class Say(str):
    """Field metadata: what the field must be, said in place of pydantic's words."""


def fail(msg: str):
    """Inside a validator: fail with `msg`, the rest of the line after the key."""
    raise PydanticCustomError("fdc", msg)


def rule(ok, msg: str) -> AfterValidator:
    """A validator failing with `msg` (its {} the value as a list) unless `ok(value)`."""
    return AfterValidator(lambda v: v if ok(v) else fail(msg.format(list(v))))


def _unique(what: str) -> AfterValidator:
    return rule(lambda v: len(set(v)) == len(v), f"lists a {what} twice: {{}}")


def _path(p, info: ValidationInfo, exists: bool = False):
    """A file path (of a file that exists, if `exists`), a relative one resolved against the config's folder."""
    if not isinstance(p, str):
        return p  # then refused as not a string
    if "\x00" in p or not p:
        fail(f"must be a file path (a non-empty string), got {p!r}")
    try:
        q = Path(p).expanduser()
        p = str(q if q.is_absolute() else (info.context["base_dir"] / q).resolve())
        return p if not exists or Path(p).is_file() else fail(f"names a missing file: {p}")
    except (RuntimeError, OSError) as exc:
        fail(f"is not a usable path: {p!r} ({exc})")


def _per_joint(n: int | None = None):
    """A validator: one number broadcast to n entries, a list of numbers checked to have n (None: the arm's nv)."""
    def check(v, info: ValidationInfo):
        size = n or info.context["nv"]
        number = lambda x: isinstance(x, (int, float)) and not isinstance(x, bool)  # noqa: E731
        if isinstance(v, list) and all(map(number, v)) and len(v) != size:
            fail(f"must have {size} entries, got {len(v)}")
        return [v] * size if number(v) else v
    return BeforeValidator(check)


Variable = Literal["k_scale", "damping_ratio", "b0", "a", "f_cut", "ka_scale", "kp_scale", "ki_scale"]
Tunable = Literal["f_cut", "b0", "a", "k_scale", "damping_ratio"]
BuiltinPath, Scale = Literal["wrist", "elbow", "shoulder"], Literal["linear", "log"]
LineSearchPaths = Literal["batch", "next"]  # which paths judge a line search's trials (studies.tune_step.make_step)
Descent = Literal["joint", "common"]  # a step down L, or down the tracking term and the tail together (studies.tune)
VARIABLES, TUNABLE, BUILTIN_PATHS = get_args(Variable), get_args(Tunable), get_args(BuiltinPath)
LINE_SEARCH_PATHS, DESCENTS = get_args(LineSearchPaths), get_args(Descent)
NONNEGATIVE = ("b0",)  # variables that may be 0; every other must stay > 0
_KA, _KP, _KI = nric_defaults(TASK_DIM)  # eq. (25), the Indy7's NRIC gains

# The field types of a TOML file: strict (no "1" for 1, no 1 for true), finite, bounded.
Real = Annotated[float, Strict(), AllowInfNan(False)]
Positive, NonNegative = Annotated[Real, Field(gt=0)], Annotated[Real, Field(ge=0)]
Int = Annotated[int, Strict()]
PositiveInt, Seed, Points = Annotated[Int, Field(gt=0)], Annotated[Int, Field(ge=0)], Annotated[Int, Field(ge=2)]
Flag, Text = Annotated[bool, Strict()], Annotated[str, Strict()]
File = Annotated[Text, BeforeValidator(_path), Say("must be a file path (a non-empty string)")]
ExistingFile = Annotated[Text, BeforeValidator(lambda p, info: _path(p, info, exists=True))]
Auto = BeforeValidator(lambda v: None if v == "auto" else v)  # "auto": None, the library's choice
TaskVector = Annotated[tuple[Positive, ...], _per_joint(TASK_DIM)]  # (6,), or one number for all
JointLimits = Annotated[tuple[Positive, ...], _per_joint()]  # (nv,), or one number
JointGains = Annotated[tuple[NonNegative, ...], _per_joint()]  # (nv,), or one number
Payload = Annotated[tuple[NonNegative, ...], rule(lambda v: len(v) == 2 and v[0] <= v[1],
                                                  "must be [lo, hi] with 0 <= lo <= hi [kg], got {}")]
ReadFromModel = Annotated[Int, BeforeValidator(lambda v: fail("is read from the nominal model, not given"))]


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
    dtype: Literal["float32", "float64"] = "float64"
    backend: Backend = Backend.AUTO
    nominal_model: File | None = None  # MJCF or URDF path; None: models/indy7.xml
    real_model: File | None = None  # None: models/indy7_real.xml for the Indy7, else derived (model.real_plant)
    site: Text = "tcp"  # end effector: a site, or a body / URDF link of the nominal (and real) model
    nv: ReadFromModel = 6  # joints of the nominal model (they size [limits] and [base] Ka, Kp, Ki)
    _later = ("governor", "margin", "jerk_time")  # hashed only when not at their defaults (`_Hashed`)

    def controller(self, **overrides) -> ControllerConfig:
        """The static controller configuration of this study."""
        fields = dict(dt=self.dt, backend=self.backend, nric=self.nric, margin=self.margin, jerk_time=self.jerk_time)
        fields |= {"saturation": self.saturation} if self.saturation is not None else {}
        fields |= {"governor": self.governor} if self.governor != Governor.NONE else {}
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
    Ka: JointGains = _KA  # [N m s/rad] (config_reader: nric_defaults(nv) for another arm)
    Kp: JointGains = _KP  # [1/s]
    Ki: JointGains = (_KI,) * TASK_DIM  # [1/s^2]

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

    kind: Literal["grid", "uniform", "sobol"]
    axes: tuple[Axis, ...]
    n: PositiveInt | None = None  # number of gain sets (uniform, sobol)
    points: Points | None = None  # default grid points per axis
    seed: Seed = 0

    @property
    def size(self) -> int:
        return int(np.prod([ax.points or self.points for ax in self.axes])) if self.kind == "grid" else int(self.n)


@dataclasses.dataclass(frozen=True)
class TrajectorySpec:
    """Which trajectories: built-in singular paths, .npz files, random singular paths."""

    builtin: Annotated[tuple[BuiltinPath, ...], Say(f"must be a list of {', '.join(BUILTIN_PATHS)}"),
                       _unique("path")] = ()
    files: Annotated[tuple[ExistingFile, ...], Say("must be a list of file paths")] = ()
    random_n: Annotated[PositiveInt, Field(description="number of random singular paths")] = 0
    random_seed: Seed = 0  # of the random paths, and of the payload draw
    payload_kg: Payload | None = None  # [kg] the real plant's payload, uniform per path in [lo, hi]
    _later = ("payload_kg",)  # hashed only when given (`_Hashed`)

    @property
    def count(self) -> int:
        return len(self.builtin) + len(self.files) + self.random_n


@dataclasses.dataclass(frozen=True)
class ModelVariants:
    """Model variants, every combination of payload and inertia scale, applied to one model."""

    apply_to: Literal["nominal", "real"] = "nominal"  # the real one needs study.nric
    payload_kg: Annotated[tuple[NonNegative, ...], Field(min_length=1)] = ()  # () keeps the model's payload
    inertia_scale: Annotated[tuple[Positive, ...], Field(min_length=1)] = ()  # () keeps 1; scales masses, inertias

    def table(self) -> list[tuple[float, float]]:
        """(payload [kg] or NaN for the model's own, inertia scale) for each variant."""
        return [(p, s) for p in (self.payload_kg or (float("nan"),)) for s in (self.inertia_scale or (1.0,))]


@dataclasses.dataclass(frozen=True)
class TuneSettings:
    """Gradient tuning of log-parameters against the tracking loss and eq. (3)."""

    params: Annotated[tuple[Tunable, ...], Field(min_length=1), _unique("parameter"),
                      Say(f"must be a non-empty list of {', '.join(TUNABLE)}")] = ("f_cut", "b0", "a")  # in log space
    learning_rate: Positive = 0.05  # adam, on log-parameters
    epochs: PositiveInt = 20
    batch_size: PositiveInt = 4  # training trajectories per gradient step
    chunk: PositiveInt = 100  # [steps] checkpointed segment of the rollout
    constraint: Literal["penalty", "augmented_lagrangian"] = "augmented_lagrangian"
    penalty: Positive = 10.0  # [1/s] fixed weight mu, or the initial rho of the augmented Lagrangian
    rho_growth: Annotated[Real, Field(ge=1)] = 2.0  # rho *= growth when an epoch's violation fell by less than 4x
    rho_max: Positive = 1e4  # [1/s]
    margin: Annotated[Real, Field(ge=0, lt=1, description="limits shrink to (1 - margin) x eq. (3)")] = 0.0
    # the peak ratios are measured against (1 - margin) x eq. (3); the controller keeps eq. (3)
    pos_ref_mm: Annotated[Positive | None, Auto] = None  # [mm] tracking normalisation; None: the base gains' value
    rot_ref_deg: Annotated[Positive | None, Auto] = None  # [deg]
    sharpness: Annotated[Real, Field(ge=1)] = 8.0  # n of the smooth saturation used for gradients
    aggregate: Literal["mean", "max", "per_path"] = "mean"  # paths' constraints: mean, smooth max, own multipliers
    temperature: Positive = 20.0  # of the smooth maximum over paths (aggregate = "max")
    tracking: Literal["ratio", "log"] = "ratio"  # "ratio": e / ref; "log": log(e / ref), scale-free per path
    checkpoint_every: PositiveInt = 1  # [steps] between checkpoints (--resume continues from the last)
    schedule: Literal["constant", "cosine", "warmup_cosine"] = "constant"  # adam's step size (studies.tune._optimizer)
    gradient_saturation: Literal["smooth", "exact"] = "smooth"  # gradients through a smooth surrogate, or the study's
    line_search: Seed = 0  # k > 0: each step takes the best of 1, 1/2, ..., 2^-(k-1) of adam's update, or none
    line_search_paths: LineSearchPaths = "batch"  # the trials judged on the step's own paths, or the next step's
    line_search_keep_inside: Flag = False  # a trial may not have more paths outside the limits than the start
    data_seed: Seed | None = None  # of the data order (which paths each step sees); None: study.seed
    clip_norm: Positive | None = None  # the gradient's global norm is clipped to this before adam; None: not
    tail_fraction: Annotated[Real, Field(ge=0, le=1, description="the share of paths in the tail")] = 0.0
    # alpha > 0: + penalty x (CVaR_alpha of the peak ratios - tail_target)+ (tune.py)
    tail_target: Positive = 1.0  # the CVaR of the members' peak ratios that costs nothing
    descent: Descent = "joint"  # "common": each step lowers the tracking term and the tail CVaR together
    _later = ("tracking", "schedule", "gradient_saturation", "line_search", "line_search_paths",  # (`_Hashed`)
              "line_search_keep_inside", "data_seed", "clip_norm", "tail_fraction", "tail_target", "descent")


class _Hashed:
    """A config and its hash. A table's `_later` fields were added after studies were first saved: they are
    left out of the hash at their defaults, so that a sweep or tuning run started before they existed resumes."""

    def to_dict(self) -> dict:
        """The fields but `source`, the tables as dicts; a table's `_later` fields left out at their defaults."""
        d = dataclasses.asdict(self)
        d.pop("source")
        for table, fields in [(self, d)] + [(getattr(self, k), v) for k, v in d.items() if isinstance(v, dict)]:
            for k in getattr(table, "_later", ()):
                if fields[k] == getattr(type(table), k):
                    del fields[k]
        return d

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
    batch_size: Annotated[PositiveInt | None, Auto] = None  # rows per batch and part file; None: the most that fit
    vector_width: PositiveInt | None = None  # rows vmapped together per device; None: the device's share
    unroll: PositiveInt = 1  # steps per compiled loop iteration (`rollout`): fewer kernel launches on a GPU
    scalar: Flag = False  # the step traced entry by entry (`rollout`): fused on a GPU, slow on a CPU; chain only
    source: str = "<dict>"

    kind, _later = "sweep", ("unroll", "scalar")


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


def config_hash(cfg: _Hashed, extra: str = "") -> str:
    """16 hex digits of sha256 over the canonical JSON of `cfg.to_dict()`, then `extra`."""
    return hashlib.sha256((json.dumps(cfg.to_dict(), sort_keys=True, default=str) + extra).encode()).hexdigest()[:16]
