"""Study configurations: TOML files parsed into frozen dataclasses, validated before any tracing.

A sweep file has `[design]` and `[vary.<gain>]` tables; a tuning file has `[tune]`, `[train]` and
`[holdout]`. Both share `[study]` (controller mode, time step, duration, precision), `[base]` (the
gains that are not varied; `fdc_jax.control.gains.paper()` by default) and `[limits]` (eq. (3), the values
of eq. (24) by default). studies/configs/*.toml document every key with its unit.

Every error is a ValueError of one line that names the offending key, e.g.
``study config frontier.toml: key 'vary.f_cut.range' must have lo < hi, got [200.0, 20.0]``.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math

import numpy as np

from fdc_jax.control.config import ControllerConfig, DT, JERK_TIME, mode
from fdc_jax.control.gains import F_CUT_DEFAULT, Gains, make_gains, PAPER_K
from fdc_jax.control.limits import PAPER_QD_MAX_DEG, PAPER_QDD_MAX_DEG, Limits, make_limits

VARIABLES = ("k_scale", "damping_ratio", "b0", "a", "f_cut", "ka_scale", "kp_scale", "ki_scale")
TUNABLE = ("f_cut", "b0", "a", "k_scale", "damping_ratio")
DESIGNS = ("grid", "uniform", "sobol")
SCALES = ("linear", "log")
BUILTIN_PATHS = ("wrist", "elbow", "shoulder")
DTYPES = ("float32", "float64")
CONSTRAINTS = ("penalty", "augmented_lagrangian")
AGGREGATES = ("mean", "max", "per_path")  # how the training paths' constraints combine
TRACKINGS = ("ratio", "log")  # tracking term per path: error / ref, or log(error / ref) (scale-free)
SCHEDULES = ("constant", "cosine", "warmup_cosine")  # adam's step size over the run (studies.tune._optimizer)
LINE_SEARCH_PATHS = ("batch", "next")  # which paths judge a line search's trials (studies.tune.make_step)
DESCENTS = ("joint", "common")  # a step down L, or down the tracking term and the tail together (studies.tune)
GRADIENT_SATURATIONS = ("smooth", "exact")  # what the gradient flows through: a smooth surrogate, or the judged one
_NONNEGATIVE = ("b0",)  # may be 0; every other variable must stay > 0


@dataclasses.dataclass(frozen=True)
class Study:
    """What is simulated: controller mode, timing, precision and models."""

    name: str = "study"
    seed: int = 0  # seeds the design and the random trajectories unless they give their own
    mode: str = "JD+CFS"  # fdc_jax.control.config.mode name
    saturation: str | None = None  # overrides the mode's spring-force saturation
    governor: str = "none"  # eq. (3) imposed on the nominal acceleration (fdc_jax.control.governor)
    margin: float = ControllerConfig.margin  # governor, constraint saturations: margin x eq. (3) (not tune.margin)
    jerk_time: float = JERK_TIME  # [s] governor "jerk": ramp time of an acceleration to its limit
    nric: bool = False  # judge the real plant driven through NRIC (eq. 6)
    dt: float = DT  # [s] control period
    duration: float = 10.0  # [s] trajectory length
    dtype: str = "float64"
    backend: str = "auto"
    nominal_model: str | None = None  # MJCF or URDF path; None: models/indy7.xml
    real_model: str | None = None  # None: models/indy7_real.xml for the Indy7, else derived (model.real_plant)
    site: str = "tcp"  # end effector: a site, or a body / URDF link of the nominal (and real) model
    nv: int = 6  # joints of the nominal model (read from it; sizes [limits] and [base] Ka, Kp, Ki)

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

    qd_max_deg: tuple[float, ...] = PAPER_QD_MAX_DEG  # (nv,) [deg/s]
    qdd_max_deg: tuple[float, ...] = PAPER_QDD_MAX_DEG  # (nv,) [deg/s^2]

    def limits(self) -> Limits:
        return make_limits(self.qd_max_deg, self.qdd_max_deg)


@dataclasses.dataclass(frozen=True)
class BaseGains:
    """Arguments of `make_gains` for the gains a study does not vary (eqs. (23), (25) by default)."""

    K: tuple[float, ...] = tuple(float(k) for k in PAPER_K)  # (6,) [N/m] x3, [N m/rad] x3
    D: tuple[float, ...] | None = None  # (6,) [N s/m] x3, [N m s/rad] x3; or damping_ratio
    damping_ratio: float | None = 30.0  # r of D = r dt K
    b0: float = 50.0  # [N m s/rad]
    a: float = 1 / 25  # [m^3]
    f_cut: float = F_CUT_DEFAULT  # [N]
    Ka: tuple[float, ...] = (400.0,) * 4 + (600.0,) * 2  # [N m s/rad]
    Kp: tuple[float, ...] = (10.0,) * 4 + (20.0,) * 2  # [1/s]
    Ki: tuple[float, ...] = (8.0,) * 6  # [1/s^2]

    def gains(self, dt: float = DT, impedance: str = "spd") -> Gains:
        return make_gains(self.K, self.D, damping_ratio=None if self.D is not None else self.damping_ratio,
                          b0=self.b0, a=self.a, f_cut=self.f_cut, Ka=self.Ka, Kp=self.Kp, Ki=self.Ki,
                          dt=dt, impedance=impedance, nv=len(self.Ka))


@dataclasses.dataclass(frozen=True)
class Axis:
    """One varied gain: values from lo to hi on a linear or logarithmic scale."""

    name: str  # one of VARIABLES
    lo: float
    hi: float
    scale: str = "linear"
    points: int | None = None  # grid points on this axis (None: design.points)

    def values(self, u: np.ndarray) -> np.ndarray:
        """Map unit-interval coordinates u to gain values."""
        if self.scale == "log":
            return np.exp(np.log(self.lo) + u * (np.log(self.hi) - np.log(self.lo)))
        return self.lo + u * (self.hi - self.lo)


@dataclasses.dataclass(frozen=True)
class Design:
    """How the gain sets are drawn: a full grid, uniform random or scrambled Sobol points."""

    kind: str  # "grid", "uniform" or "sobol"
    axes: tuple[Axis, ...]
    n: int | None = None  # number of gain sets (uniform, sobol)
    points: int | None = None  # default grid points per axis
    seed: int = 0

    @property
    def size(self) -> int:
        if self.kind == "grid":
            return int(np.prod([ax.points or self.points for ax in self.axes]))
        return int(self.n)


@dataclasses.dataclass(frozen=True)
class TrajectorySpec:
    """Which trajectories: built-in singular paths, .npz files, random singular paths."""

    builtin: tuple[str, ...] = ()  # of BUILTIN_PATHS
    files: tuple[str, ...] = ()  # absolute paths
    random_n: int = 0
    random_seed: int = 0  # of the random paths, and of the payload draw
    payload_kg: tuple[float, float] | None = None  # [lo, hi]: the real plant's payload, uniform per path

    @property
    def count(self) -> int:
        return len(self.builtin) + len(self.files) + self.random_n


@dataclasses.dataclass(frozen=True)
class ModelVariants:
    """Model variants, every combination of payload and inertia scale, applied to one model."""

    apply_to: str = "nominal"  # "nominal" or "real" (the real one needs study.nric)
    payload_kg: tuple[float, ...] = ()  # () keeps the model's payload
    inertia_scale: tuple[float, ...] = ()  # () keeps 1; scales link masses, inertias, armature

    def table(self) -> list[tuple[float, float]]:
        """(payload [kg] or NaN for the model's own, inertia scale) for each variant."""
        return [(p, s) for p in (self.payload_kg or (math.nan,)) for s in (self.inertia_scale or (1.0,))]


@dataclasses.dataclass(frozen=True)
class SweepConfig:
    """A gain sweep: design x trajectories x model variants."""

    study: Study
    base: BaseGains
    limits: LimitSpec
    design: Design
    trajectories: TrajectorySpec
    models: ModelVariants
    batch_size: int | None = None  # rows per batch (and per part file); None: the most that fit in memory
    vector_width: int | None = None  # rows vmapped together per device; None: the device's share
    source: str = "<dict>"

    kind = "sweep"

    def to_dict(self) -> dict:
        return _to_dict(self)

    def hash(self) -> str:
        return config_hash(self)


@dataclasses.dataclass(frozen=True)
class TuneSettings:
    """Gradient tuning of log-parameters against the tracking loss and eq. (3)."""

    params: tuple[str, ...] = ("f_cut", "b0", "a")  # of TUNABLE, optimised in log space
    learning_rate: float = 0.05  # adam, on log-parameters
    epochs: int = 20
    batch_size: int = 4  # training trajectories per gradient step
    chunk: int = 100  # [steps] checkpointed segment of the rollout
    constraint: str = "augmented_lagrangian"  # or "penalty"
    penalty: float = 10.0  # [1/s] fixed weight mu, or the initial rho of the augmented Lagrangian
    rho_growth: float = 2.0  # rho *= growth when an epoch's violation fell by less than 4x
    rho_max: float = 1e4  # [1/s]
    margin: float = 0.0  # the peak ratios are measured against (1 - margin) x eq. (3); the controller keeps eq. (3)
    pos_ref_mm: float | None = None  # [mm] tracking normalisation; None: the base gains' value
    rot_ref_deg: float | None = None  # [deg]
    sharpness: float = 8.0  # n of the smooth saturation used for gradients
    aggregate: str = "mean"  # paths' constraints: "mean", "max" (smooth max) or "per_path" (own multiplier)
    temperature: float = 20.0  # of the smooth maximum over paths (aggregate = "max")
    tracking: str = "ratio"  # "ratio": e / ref; "log": log(e / ref), every path's relative change counts alike
    checkpoint_every: int = 1  # [steps] between checkpoints (--resume continues from the last)
    schedule: str = "constant"  # "cosine": the step size decays to 0 over the run, so the last iterate settles;
    # "warmup_cosine": it first rises from 0 over WARMUP_FRACTION of the run (for warm starts)
    gradient_saturation: str = "smooth"  # "exact": train through the study's own saturation (a.e. differentiable)
    line_search: int = 0  # k > 0: each step takes the best of 1, 1/2, ..., 2^-(k-1) of adam's update, or none
    line_search_paths: str = "batch"  # the trials judged on the step's own paths, or "next": the next step's
    line_search_keep_inside: bool = False  # a trial may not have more paths outside the limits than the start
    data_seed: int | None = None  # of the data order (which paths each step sees); None: study.seed
    clip_norm: float | None = None  # the gradient's global norm is clipped to this before adam; None: not clipped
    tail_fraction: float = 0.0  # alpha > 0: + penalty x (CVaR_alpha of the peak ratios - tail_target)+ (tune.py)
    tail_target: float = 1.0  # the CVaR of the members' peak ratios that costs nothing
    descent: str = "joint"  # "common": each step lowers the tracking term and the tail CVaR together (tune.py)


@dataclasses.dataclass(frozen=True)
class TuneConfig:
    """A tuning study: optimise on `train`, judge on `holdout`."""

    study: Study
    base: BaseGains
    limits: LimitSpec
    tune: TuneSettings
    train: TrajectorySpec
    holdout: TrajectorySpec
    source: str = "<dict>"

    kind = "tune"

    def to_dict(self) -> dict:
        return _to_dict(self)

    def hash(self) -> str:
        return config_hash(self)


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
    """16 hex digits of sha256 over the canonical JSON of the config (source path excluded, and the
    fields added later left out while at their defaults: study.governor "none", study.margin 0.95,
    study.jerk_time 0.05 s, tune.tracking "ratio",
    tune.schedule "constant", tune.gradient_saturation "smooth", tune.line_search 0,
    tune.line_search_paths "batch", tune.line_search_keep_inside false, tune.data_seed and
    tune.clip_norm None, tune.tail_fraction 0, tune.tail_target 1, tune.descent "joint", no payload_kg of
    train or holdout).

    Args:
      cfg: a study config dataclass.
      extra: text appended before hashing.

    Returns:
      The 16-character hex digest.
    """
    text = json.dumps(_to_dict(cfg), sort_keys=True, default=str) + extra
    return hashlib.sha256(text.encode()).hexdigest()[:16]



