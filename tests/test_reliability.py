"""Reliability: hand-written configs, extreme targets and gains that blow up on purpose.

The study-config reader fuzzed with TOML-like tables; targets out of reach, through a joint limit
and jumping 1 m, run to the end with finite metrics; diverging rows of a sweep flagged, left out of
the aggregates and without effect on their batch neighbours; output folders checked before any
compute; sweeps reproducible to the bit; SPD regulation stable over the gains of eq. (12) and the
metrics independent of the log decimation (hypothesis, bounded).
"""

from __future__ import annotations

import copy
import dataclasses
import errno
import hashlib
import json
import shutil
import tomllib
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pandas as pd
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

import fdc_jax.studies.sweep as sweep
import fdc_jax.studies.tune_run as tune
from fdc_jax.sim import trajectories as tj
from fdc_jax.control.config import mode
from fdc_jax.control.gains import Gains, paper
from fdc_jax.control.limits import paper_limits
from fdc_jax.sim.metrics import BLOWUP_QD, to_dict
from fdc_jax.sim.rollout import simulate, simulate_jit
from fdc_jax.studies.config import BaseGains, Study, TuneSettings, VARIABLES
from fdc_jax.studies.config_reader import parse_study_config
from fdc_jax.studies.sweep import run_sweep, summarize
from fdc_jax.control.targets import Trajectory
from testlib import wrist_line

DT = 0.0005  # [s]
HOME = np.deg2rad([0.0, 0.0, -90.0, 0.0, -90.0, 0.0])
HOME_P = np.array([0.35, -0.1865, 0.5215])  # [m] tcp at HOME
HOME_R = np.diag([-1.0, 1.0, -1.0])  # tcp at HOME: 180 deg about y
LIMITS = paper_limits()
_TOL_SOLO = 1e-12  # relative: a row of a vmapped sweep batch against the same gains run alone
_TOL_DECIMATION = 1e-12  # relative: XLA fuses the step per decimation (observed: 1 ulp in qdd_ratio)
_TOL_ENERGY = 1e-9  # relative excess of the spring energy over its initial value


def _finite_metrics(metrics) -> dict:
    """`to_dict(metrics)`, asserting every value finite (diverged_at_s: None exactly when not diverged;
    the joint-range margins: None, as LIMITS has no joint ranges)."""
    m = to_dict(metrics)
    assert isinstance(m["diverged"], bool)
    for k, v in m.items():
        if k == "diverged":
            continue
        if k == "diverged_at_s" and not m["diverged"]:
            assert v is None
            continue
        if k in ("q_range_margin_deg", "q_range_margin_min_deg"):
            assert LIMITS.q_min is None and v in (None, [None] * 6), (k, v)
            continue
        assert np.all(np.isfinite(v)), (k, v)
    return m


def _constant(p, R, T: int) -> Trajectory:
    """A constant target (p, R) from rest at HOME."""
    z = np.zeros((T, 3))
    return Trajectory(DT * np.arange(T), np.tile(p, (T, 1)), np.tile(R, (T, 1, 1)), z, z, z, z, HOME)


def _guard(monkeypatch):
    """Make any trajectory build, compile or rollout of a sweep fail the test."""
    def fail(*a, **k):
        raise AssertionError("compute started before the output folder was checked")

    class NoBatch:
        lower = __call__ = staticmethod(fail)
    monkeypatch.setattr(sweep, "sweep_batch", NoBatch())
    monkeypatch.setattr(sweep, "load_trajectories", fail)
    monkeypatch.setattr(sweep, "study_robot", fail)


# ------------------------------------------------------------------------------------------------
# The study-config reader, fuzzed
# ------------------------------------------------------------------------------------------------

_SWEEP = {"study": {"duration": 0.1}, "design": {"kind": "sobol", "n": 4},
          "vary": {"f_cut": {"range": [20.0, 2000.0], "scale": "log"}}, "trajectories": {"builtin": ["wrist"]}}
_TUNE = {"study": {"duration": 0.1}, "tune": {"epochs": 2}, "train": {"builtin": ["wrist"]},
         "holdout": {"builtin": ["elbow"]}}
_TRAJ_KEYS = ["builtin", "files", "random"]
_SECTION_KEYS = {
    "study": [f.name for f in dataclasses.fields(Study)],
    "base": [f.name for f in dataclasses.fields(BaseGains)],
    "limits": ["qd_max_deg", "qdd_max_deg"],
    "design": ["kind", "n", "points", "seed"],
    "vary": list(VARIABLES),
    "trajectories": _TRAJ_KEYS, "train": _TRAJ_KEYS, "holdout": _TRAJ_KEYS,
    "models": ["apply_to", "payload_kg", "inertia_scale"],
    "sweep": ["batch_size", "vector_width", "unroll", "scalar"],
    "tune": [f.name for f in dataclasses.fields(TuneSettings)],
}
_WORDS = st.sampled_from(["wrist", "elbow", "knee", "grid", "sobol", "uniform", "log", "linear", "JD+CFS", "FDC",
                          "Simple", "float32", "float64", "auto", "chain", "real", "nominal", "f_cut", "b0",
                          "k_scale", "penalty", "continuous", "smooth", "", "models/indy7.xml"])
_SCALARS = st.one_of(st.booleans(), st.integers(-3, 12), st.integers(-2**63, 2**63 - 1), st.floats(),
                     st.floats(-1e3, 1e7), _WORDS, st.text(max_size=6), st.datetimes(), st.dates(), st.times())
_VALUES = st.recursive(_SCALARS, lambda inner: st.lists(inner, max_size=7) | st.dictionaries(
    st.sampled_from(["range", "scale", "points", "n", "seed"]) | st.text(max_size=4), inner, max_size=3),
    max_leaves=12)
_AXES = st.dictionaries(st.sampled_from(["range", "scale", "points", "step"]),
                        _VALUES | st.lists(st.floats(-10.0, 1e4), min_size=2, max_size=2), max_size=3)


@st.composite
def _configs(draw) -> dict:
    """A valid sweep or tuning table with 1-4 random edits: a key set to any TOML value, a section
    dropped or replaced, an unknown section."""
    cfg = copy.deepcopy(draw(st.sampled_from([_SWEEP, _TUNE])))
    for _ in range(draw(st.integers(1, 4))):
        section = draw(st.sampled_from([*_SECTION_KEYS, "bogus"]))
        action = draw(st.sampled_from(["set", "set", "set", "drop", "replace"]))
        if action == "drop":
            cfg.pop(section, None)
        elif action == "replace" or not isinstance(cfg.get(section, {}), dict):
            cfg[section] = draw(_VALUES)
        else:
            key = draw(st.sampled_from(_SECTION_KEYS.get(section, ["x"])) | st.text(max_size=5))
            cfg.setdefault(section, {})[key] = draw(_AXES if section == "vary" else _VALUES)
    return cfg


_FUZZ_DIR = Path(__file__).resolve().parent / "no-such-folder"  # relative paths resolve here: no file exists


@settings(max_examples=60, deadline=None)
@given(data=_configs())
def test_fuzzed_configs_raise_only_value_errors(data):
    try:
        cfg = parse_study_config(data, source="fuzz.toml", base_dir=_FUZZ_DIR)
    except ValueError as exc:
        msg = str(exc)
        assert msg.startswith("study config fuzz.toml: ") and "\n" not in msg, msg
    else:
        assert cfg.kind in ("sweep", "tune")
        assert parse_study_config(data, source="fuzz.toml", base_dir=_FUZZ_DIR) == cfg
        assert len(cfg.hash()) == 16


def test_a_key_with_a_line_break_gets_a_one_line_error():
    """The case the fuzzing found: a TOML key may hold any character; the message escapes it."""
    with pytest.raises(ValueError) as info:
        parse_study_config({"study": {"a\nb\t": 1}, "design": {}}, source="fuzz.toml", base_dir=_FUZZ_DIR)
    assert "\n" not in str(info.value) and "key 'study.a\\nb\\t' is unknown" in str(info.value)


@pytest.mark.parametrize("section, edit, key", [
    ("study", {"nominal_model": 5}, "study.nominal_model"),
    ("study", {"real_model": "~no-such-user/indy7_real.xml"}, "study.real_model"),
    ("trajectories", {"files": ["~no-such-user/path.npz"]}, "trajectories.files"),
    ("trajectories", {"files": ["a\x00b.npz"]}, "trajectories.files"),
    ("trajectories", {"files": ["x" * 300 + ".npz"]}, "trajectories.files"),
])
def test_paths_are_checked_by_the_reader(tmp_path, section, edit, key):
    cfg = copy.deepcopy(_SWEEP)
    cfg.setdefault(section, {}).update(edit)
    with pytest.raises(ValueError, match=f"key '{key}'"):
        parse_study_config(cfg, base_dir=tmp_path)


# ------------------------------------------------------------------------------------------------
# Extreme targets
# ------------------------------------------------------------------------------------------------

_T_EXTREME = 300  # steps (0.15 s); test_cli's in-process simulation runs the same program


def _through_joint_limit(robot, T: int) -> Trajectory:
    """The tcp path of a minimum-jerk turn of joint 1 from 0 to 200 deg: past its 175 deg limit."""
    s, ds, dds = tj.min_jerk(np.linspace(0.0, 1.0, T))
    span, duration = np.deg2rad([200.0, 0, 0, 0, 0, 0]), (T - 1) * DT
    q = HOME + s[:, None] * span
    return tj.from_joint_path(robot, q, ds[:, None] * span / duration, dds[:, None] * span / duration**2)


def _extreme_targets(robot) -> dict[str, Trajectory]:
    T = _T_EXTREME
    flip = np.diag([1.0, -1.0, -1.0]) @ HOME_R  # 180 deg about x: the log map's cut locus
    step = _constant(HOME_P, HOME_R, T)
    step = step._replace(p=step.p + (np.arange(T) >= T // 3)[:, None] * np.array([1.0, 0.0, 0.0]))
    return {"2 m away": _constant(HOME_P + [2.0, 0.0, 0.0], HOME_R, T), "step of 1 m": step,
            "through a joint limit": _through_joint_limit(robot, T), "flipped": _constant(HOME_P, flip, T)}


@pytest.fixture(scope="module")
def extreme(nominal):
    """(metrics dict, log) of FDC JD+CFS with the paper's gains on each extreme target."""
    out = {}
    for name, traj in _extreme_targets(nominal).items():
        metrics, log = simulate_jit(nominal, paper(), jax.tree_util.tree_map(jnp.asarray, traj), mode("JD+CFS"),
                                    LIMITS)
        out[name] = (_finite_metrics(metrics), jax.device_get(log))
    return out


@pytest.mark.parametrize("name", ["2 m away", "step of 1 m", "through a joint limit", "flipped"])
def test_extreme_targets_run_to_the_end_with_finite_metrics(extreme, name):
    """JD+CFS saturates the spring force, so however far the target, the rollout is not flagged
    diverged: it runs every step, the state moving to the last one, the peak speed under the guard."""
    m, log = extreme[name]
    assert m["diverged"] is False and m["diverged_at_s"] is None
    q = np.asarray(log.q)
    assert np.any(q[-1] != q[-2])  # still moving at the end: not frozen by the blow-up guard
    assert np.abs(np.asarray(log.qd)).max() < BLOWUP_QD
    for field, x in log._asdict().items():
        assert np.all(np.isfinite(x)), field
    assert np.asarray(log.q).shape == (_T_EXTREME, 6)


def test_extreme_targets_report_their_errors_and_violations(extreme):
    assert extreme["2 m away"][0]["pos_err_max_mm"] == pytest.approx(2000.0, rel=1e-3)
    assert extreme["step of 1 m"][0]["pos_err_max_mm"] >= 990.0
    assert extreme["flipped"][0]["rot_err_max_deg"] == pytest.approx(180.0, rel=1e-3)
    m = extreme["through a joint limit"][0]
    assert m["qd_ratio_max"] > 1.0 and m["time_outside_s"] > 0.0 and m["qd_violation"] > 0.0


# ------------------------------------------------------------------------------------------------
# Divergence contained in a sweep
# ------------------------------------------------------------------------------------------------

# The explicit-Euler PD of eq. (22) (mode "FDC") diverges at high stiffness (Fig. 4): the two stiffer
# gain sets of four. One batch of 8 rows, vmapped together.
DIVERGING = {"study": {"mode": "FDC", "duration": 0.1, "seed": 7},
             "base": {"K": [1e3, 1e3, 1e3, 33.3, 33.3, 33.3], "damping_ratio": 100.0},
             "design": {"kind": "grid", "points": 4}, "vary": {"k_scale": {"range": [0.3, 30.0], "scale": "log"}},
             "trajectories": {"builtin": ["wrist"]}, "sweep": {"batch_size": 8, "vector_width": 8}}


def _diverging_paths() -> dict[str, Trajectory]:
    return {"near": wrist_line(q5_end_deg=-85.0), "far": wrist_line(q5_end_deg=-60.0)}


@pytest.fixture(scope="module")
def diverging(tmp_path_factory) -> pd.DataFrame:
    out = tmp_path_factory.mktemp("diverging") / "out"
    return pd.read_parquet(run_sweep(DIVERGING, out, progress=False, trajectories=_diverging_paths()))


def test_diverged_rows_are_flagged_with_finite_metrics(diverging):
    df = diverging
    div = df["diverged"].to_numpy()
    assert div.dtype == bool and 0 < div.sum() < len(df)
    assert not div[df["gain_set"] == 0].any() and div[df["gain_set"] == 3].all()  # soft converges, stiff blows up
    assert df.loc[div, "diverged_at_s"].between(0.0, 0.1).all() and df.loc[~div, "diverged_at_s"].isna().all()
    metrics = [c for c in df.columns if c.startswith(("pos_", "rot_", "qd", "time_"))]
    assert np.isfinite(df[metrics].to_numpy()).all()


def test_summaries_leave_diverged_rows_out(diverging):
    df = diverging
    by_set = summarize(df)
    assert by_set.attrs["n_diverged"] == int(df["diverged"].sum()) and by_set.attrs["n_rows"] == len(df)
    np.testing.assert_array_equal(by_set["n_diverged"], df.groupby("gain_set")["diverged"].sum())
    assert not by_set.loc[by_set["n_diverged"] > 0, "feasible"].any()
    by_path = summarize(df, by=("trajectory",))  # each group mixes diverged and converged rows
    for _, row in by_path.iterrows():
        ok = df[(df["trajectory"] == row["trajectory"]) & ~df["diverged"]]
        assert 0 < len(ok) < row["n_rows"]
        assert row["pos_err_rms_mm_mean"] == pytest.approx(ok["pos_err_rms_mm"].mean(), rel=1e-14)
        assert row["qdd_ratio_max_max"] == ok["qdd_ratio_max"].max()


def test_converged_rows_equal_their_gains_run_alone(diverging, nominal):
    cfg = parse_study_config(DIVERGING)
    control, limits, paths = cfg.study.controller(), cfg.limits.limits(), _diverging_paths()
    ok = diverging[~diverging["diverged"]]
    assert len(ok) >= 2
    for _, row in ok.iterrows():
        vec = lambda k: jnp.asarray([row[f"gain_{k}_{j}"] for j in range(1, 7)])
        g = Gains(K=vec("K"), D=vec("D"), b0=jnp.asarray(row["gain_b0"]), a=jnp.asarray(row["gain_a"]),
                  f_cut=jnp.asarray(row["gain_f_cut"]), Ka=vec("Ka"), Kp=vec("Kp"), Ki=vec("Ki"))
        traj = jax.tree_util.tree_map(jnp.asarray, paths[row["trajectory"]])
        solo = to_dict(simulate_jit(nominal, g, traj, control, limits, decimation=traj.t.shape[0])[0])
        for k, v in solo.items():
            got = [row[f"{k}_{j + 1}"] for j in range(6)] if isinstance(v, list) else row[k]
            # to_dict writes "not applicable" (NaN, or the inf of a joint without a range) as None
            v = [np.nan if x is None else x for x in v] if isinstance(v, list) else (np.nan if v is None else v)
            got = np.where(np.isfinite(np.asarray(got, float)), got, np.nan)
            np.testing.assert_allclose(got, v, rtol=_TOL_SOLO, atol=1e-300, equal_nan=True, err_msg=k)


# ------------------------------------------------------------------------------------------------
# Output folders, checked before any compute; a disk that fills mid-run
# ------------------------------------------------------------------------------------------------

def test_unwritable_out_dir_fails_before_compute(tmp_path, monkeypatch):
    _guard(monkeypatch)
    (tmp_path / "file").write_text("x")
    with pytest.raises(OSError, match="not writable") as info:
        run_sweep(DIVERGING, tmp_path / "file" / "out", progress=False)
    assert "\n" not in str(info.value)


def test_full_disk_fails_before_compute(tmp_path, monkeypatch):
    _guard(monkeypatch)
    monkeypatch.setattr(shutil, "disk_usage", lambda p: shutil._ntuple_diskusage(10 << 30, 10 << 30, 4096))
    with pytest.raises(OSError, match="MiB free") as info:
        run_sweep(DIVERGING, tmp_path / "full", progress=False)
    assert "\n" not in str(info.value) and "MiB" in str(info.value)
    assert not any((tmp_path / "full").iterdir())  # no manifest, no parts


def test_bad_model_in_config_fails_before_compile(tmp_path, monkeypatch):
    class NoBatch:
        def lower(self, *a, **k):
            raise AssertionError("compiled with a missing model")
    monkeypatch.setattr(sweep, "sweep_batch", NoBatch())
    cfg = copy.deepcopy(DIVERGING)
    cfg["study"]["nominal_model"] = str(tmp_path / "absent.xml")
    with pytest.raises(ValueError, match="model file not found"):
        run_sweep(cfg, tmp_path / "out", progress=False, trajectories={"a": wrist_line(T=20)})


def _no_tune_compute(*a, **k):
    raise AssertionError("compute started before the output folder was checked")


def test_unwritable_tune_out_dir_fails_before_compute(tmp_path, monkeypatch):
    monkeypatch.setattr(tune, "make_problem", _no_tune_compute)
    (tmp_path / "file").write_text("x")
    with pytest.raises(OSError, match="not writable"):
        tune.run_tune(_TUNE, tmp_path / "file" / "out", progress=False)


def test_full_disk_fails_tune_before_compute(tmp_path, monkeypatch):
    monkeypatch.setattr(tune, "make_problem", _no_tune_compute)
    monkeypatch.setattr(shutil, "disk_usage", lambda p: shutil._ntuple_diskusage(10 << 30, 10 << 30, 0))
    with pytest.raises(OSError, match="free"):
        tune.run_tune(_TUNE, tmp_path / "full", progress=False)


# ------------------------------------------------------------------------------------------------
# Reproducibility and provenance
# ------------------------------------------------------------------------------------------------

SEEDED = {"study": {"name": "seeded", "duration": 0.05, "mode": "JD+CFS", "seed": 11},
          "design": {"kind": "sobol", "n": 4},
          "vary": {"f_cut": {"range": [20.0, 2000.0], "scale": "log"}, "b0": {"range": [0.0, 100.0]}},
          "trajectories": {"builtin": ["wrist"]}, "sweep": {"batch_size": 2, "vector_width": 2}}


def _seeded_paths() -> dict[str, Trajectory]:
    return {"near": wrist_line(T=100, q5_end_deg=-80.0)}


@pytest.fixture(scope="module")
def seeded(tmp_path_factory) -> tuple[Path, Path]:
    """The same config and seed run twice into two folders."""
    root = tmp_path_factory.mktemp("seeded")
    for name in ("a", "b"):
        run_sweep(SEEDED, root / name, progress=False, trajectories=_seeded_paths())
    return root / "a", root / "b"


def test_same_config_and_seed_give_identical_rows(seeded):
    a, b = (pd.read_parquet(d / "results.parquet") for d in seeded)
    pd.testing.assert_frame_equal(a, b, check_exact=True)
    assert a["f_cut"].nunique() == 4  # the seeded design did vary


def test_rows_record_version_config_seed_device_dtype(seeded):
    """Provenance against expectations from outside the library: the version in pyproject.toml, the
    config hash recomputed from its documented rule, the literal seed, dtype, mode, and the device."""
    df = pd.read_parquet(seeded[0] / "results.parquet")
    cfg = parse_study_config(SEEDED)
    project = tomllib.loads((Path(__file__).resolve().parents[1] / "pyproject.toml").read_text())["project"]
    fields = dataclasses.asdict(cfg)
    fields.pop("source", None)
    for key, default in (("governor", "none"), ("margin", 0.95), ("jerk_time", 0.05)):
        assert fields["study"].pop(key) == default  # added later: left out at its default (config_hash)
    assert fields["trajectories"].pop("payload_kg") is None  # likewise
    assert fields.pop("unroll") == 1  # likewise (sweep.unroll)
    assert fields.pop("scalar") is False  # likewise (sweep.scalar)
    expected_hash = hashlib.sha256(json.dumps(fields, sort_keys=True, default=str).encode()).hexdigest()[:16]
    d = jax.devices()[0]
    expected = {"fdc_jax_version": project["version"], "config_hash": expected_hash, "seed": 11,
                "device": f"{d.platform}:{d.device_kind} x{jax.device_count()}", "dtype": "float64", "mode": "JD+CFS"}
    for column, value in expected.items():
        assert (df[column] == value).all(), (column, df[column].unique(), value)
    assert df["device"].iloc[0].startswith("cpu:") or jax.default_backend() != "cpu"
    other = copy.deepcopy(SEEDED)
    other["study"]["seed"] = 12
    assert parse_study_config(other).hash() != cfg.hash()


def test_disk_full_mid_sweep_then_resume_equals_uninterrupted(seeded, tmp_path, monkeypatch):
    """ENOSPC while writing the second part: a one-line OSError, no results file; resume completes."""
    out, write = tmp_path / "out", sweep.write_part

    def full(out_dir, batch, df, chash):
        if batch == 1:
            raise OSError(errno.ENOSPC, "No space left on device")
        write(out_dir, batch, df, chash)
    monkeypatch.setattr(sweep, "write_part", full)
    with pytest.raises(OSError, match="No space left"):
        run_sweep(SEEDED, out, progress=False, trajectories=_seeded_paths())
    assert not (out / "results.parquet").exists() and (out / "parts" / "part-000000.parquet").is_file()
    monkeypatch.setattr(sweep, "write_part", write)
    run_sweep(SEEDED, out, resume=True, progress=False, trajectories=_seeded_paths())
    pd.testing.assert_frame_equal(pd.read_parquet(out / "results.parquet"),
                                  pd.read_parquet(seeded[0] / "results.parquet"), check_exact=True)


# ------------------------------------------------------------------------------------------------
# Properties
# ------------------------------------------------------------------------------------------------

_T_REGULATION = 200  # steps (0.1 s)


@pytest.fixture(scope="module")
def regulate(nominal):
    """One compiled SPD regulation (mode "Simple"): (K, D, target) -> (metrics, |e_pos| (T,), 1/2 e^T K e (T,))."""
    base, config = paper(), mode("Simple")

    @jax.jit
    def run(K, D, traj):
        metrics, log = simulate(nominal, base.replace(K=K, D=D), traj, config, LIMITS)
        e = jnp.concatenate([log.e_pos, log.e_rot], axis=-1)
        return metrics, jnp.linalg.norm(log.e_pos, axis=-1), 0.5 * jnp.sum(K * e * e, axis=-1)
    return run


def _regulation(offset: float) -> Trajectory:
    return jax.tree_util.tree_map(jnp.asarray, _constant(HOME_P + offset, HOME_R, _T_REGULATION))


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(log_k=st.lists(st.floats(2.0, 7.0), min_size=6, max_size=6), r=st.floats(1.5, 50.0, exclude_min=True))
@example(log_k=[2.0, 2.0, 4.0, 2.0, 2.0, 2.0], r=2.0)  # |e_pos| rises above its start: energy moves between axes
def test_spd_regulation_is_stable(regulate, log_k, r):
    """Any diagonal K in [1e2, 1e7] with D = r dt K, r in (1.5, 50] (eq. 12): a 1.7 mm step from rest
    runs without divergence, the spring energy 1/2 e^T K e never exceeds its initial value E0 and ends
    below it (the damping dissipates), so the position error stays within sqrt(2 E0 / min K_pos). The
    error itself need not fall monotonically: with anisotropic K, energy passing from a stiff axis to
    a soft one lengthens e.

    The step is small enough for the linear regime in which the implicit scheme is unconditionally
    stable: a 1 cm step with r < 3 and the stiffest anisotropic K spins the wrist past the blow-up
    guard (see `test_extreme_spd_gains_are_contained`)."""
    K = 10.0 ** np.asarray(log_k)
    metrics, err, energy = regulate(jnp.asarray(K), jnp.asarray(r * DT * K), _regulation(0.001))
    m = _finite_metrics(metrics)
    assert not m["diverged"]
    err, energy = np.asarray(err), np.asarray(energy)
    assert energy.max() <= energy[0] * (1 + _TOL_ENERGY) and energy[-1] < energy[0]
    assert err.max() <= np.sqrt(2 * energy[0] / K[:3].min()) * (1 + _TOL_ENERGY)


@pytest.mark.parametrize("log_k, r, diverges", [((7, 7, 7, 7, 2, 2), 1.5, True), ((7, 2, 7, 2, 7, 2), 1.5, True),
                                                 ((2, 2, 2, 2, 2, 2), 50.0, False)])
def test_extreme_spd_gains_are_contained(regulate, log_k, r, diverges):
    """A 1.7 cm step at extreme gains runs to the end: finite metrics, not NaN. The two stiff
    anisotropic K with r = 1.5 spin the wrist past the blow-up guard within a few steps: flagged
    diverged at that step, the state held from there on; the soft K with r = 50 is not flagged."""
    K = 10.0 ** np.asarray(log_k, dtype=float)
    metrics, err, _ = regulate(jnp.asarray(K), jnp.asarray(r * DT * K), _regulation(0.01))
    m = _finite_metrics(metrics)
    err = np.asarray(err)
    assert np.all(np.isfinite(err))
    assert m["diverged"] is diverges
    if diverges:
        k = round(m["diverged_at_s"] / DT)
        assert 0 < k < _T_REGULATION // 4
        assert np.all(err[k + 1:] == err[k + 1])  # contained: held at the last valid state
        assert np.any(err[1:k + 1] != err[0])  # and it moved before
    else:
        assert m["diverged_at_s"] is None and err[-1] < err[0]


_T_DECIMATION = 201  # steps: 7 and 64 leave a padded last chunk
_DECIMATIONS = (1, 7, 64)


@pytest.fixture(scope="module")
def decimated(nominal):
    """For each decimation, one compiled JD+CFS rollout (gains, trajectory) -> (metrics, log)."""
    config = mode("JD+CFS")
    return {d: jax.jit(lambda g, traj, d=d: simulate(nominal, g, traj, config, LIMITS, decimation=d))
            for d in _DECIMATIONS}


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(log_f_cut=st.floats(1.0, 3.5), b0=st.floats(0.0, 100.0), log_k=st.floats(-2.0, 1.0),
       offset=st.lists(st.floats(-0.05, 0.05), min_size=3, max_size=3))
def test_metrics_do_not_depend_on_log_decimation(decimated, log_f_cut, b0, log_k, offset):
    """Towards the wrist singularity, from a random pose offset: every metric equal for decimations
    1, 7 and 64 (the last two pad the final chunk), and the decimated logs the full log's samples."""
    base = paper()
    g = base.replace(K=base.K * 10**log_k, D=base.D * 10**log_k, f_cut=jnp.asarray(10**log_f_cut),
                     b0=jnp.asarray(b0))
    traj = jax.tree_util.tree_map(jnp.asarray, wrist_line(T=_T_DECIMATION, q5_end_deg=-88.0))
    traj = traj._replace(p=traj.p + jnp.asarray(offset))
    full, full_log = decimated[1](g, traj)
    _finite_metrics(full)
    for d in _DECIMATIONS[1:]:
        metrics, log = decimated[d](g, traj)
        assert bool(metrics.diverged) == bool(full.diverged)
        for name, a, b in zip(full._fields, full, metrics):
            np.testing.assert_allclose(np.asarray(b), np.asarray(a), rtol=_TOL_DECIMATION, atol=1e-300,
                                       equal_nan=True, err_msg=f"{name}, decimation {d}")
        for name, a, b in zip(full_log._fields, full_log, log):
            assert np.asarray(b).shape[0] == -(-_T_DECIMATION // d)
            np.testing.assert_allclose(np.asarray(b), np.asarray(a)[::d], rtol=_TOL_DECIMATION, atol=1e-300,
                                       err_msg=f"log {name}, decimation {d}")


def test_markdown_table():
    import pandas as pd
    from fdc_jax.common.files import markdown_table
    df = pd.DataFrame({"name": ["a", "b"], "x": [1.23456, 1e-9], "n": [3, 4]})
    assert markdown_table(df) == "| name | x | n |\n|---|---|---|\n| a | 1.23 | 3 |\n| b | 1e-09 | 4 |\n"
    assert markdown_table(df, digits=5).splitlines()[2] == "| a | 1.2346 | 3 |"
