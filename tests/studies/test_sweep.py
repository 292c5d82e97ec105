"""Study configs and sweeps: validation errors, the design, the rows and columns written, resuming
after kill -9 at several moments, sharding over 4 CPU devices (bitwise equal to 1 device), and
diverged rows flagged and left out of `summarize`."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import fdc_jax.studies.sweep as sweep
from fdc_jax.control.config import mode
from fdc_jax.sim.metrics import Metrics
from fdc_jax.studies.config_reader import load_study_config, parse_study_config
from fdc_jax.studies.sweep import design_points, run_sweep, summarize
from fdc_jax.control.targets import Trajectory

from testlib import wrist_line  # noqa: E402  (also used by the sweep configs below)

REPO = Path(__file__).resolve().parents[2]
HOME = np.deg2rad([0.0, 0.0, -90.0, 0.0, -90.0, 0.0])
_T = 200  # steps (0.1 s) per test trajectory


def trajectories() -> dict[str, Trajectory]:
    return {"near": wrist_line(q5_end_deg=-80.0), "far": wrist_line(q5_end_deg=-60.0)}


# 8 gain sets x 2 trajectories x 2 inertia scales = 32 rows in 6 batches of 6 (the last of 2).
SWEEP = {
    "study": {"name": "test", "duration": 0.1, "mode": "JD+CFS"},
    "design": {"kind": "sobol", "n": 8, "seed": 3},
    "vary": {"f_cut": {"range": [20.0, 2000.0], "scale": "log"}, "b0": {"range": [0.0, 100.0]}},
    "trajectories": {"builtin": ["wrist"]},  # replaced by `trajectories()` in these tests
    "models": {"inertia_scale": [1.0, 1.25]},
    "sweep": {"batch_size": 6, "vector_width": 2},
}
N_ROWS, N_BATCHES = 32, 6


def _with(base: dict, path: str, value) -> dict:
    cfg = json.loads(json.dumps(base))
    *head, last = path.split(".")
    t = cfg
    for k in head:
        t = t.setdefault(k, {})
    t[last] = value
    return cfg


# ------------------------------------------------------------------------------------------------
# Configs
# ------------------------------------------------------------------------------------------------

@pytest.mark.parametrize("path, value, key", [
    ("study.bogus", 1, "study.bogus"),
    ("extra", {}, "extra"),
    ("study.dt", "fast", "study.dt"),
    ("study.nric", 1, "study.nric"),
    ("study.mode", "PD", "study.mode"),
    ("study.dtype", "float16", "study.dtype"),
    ("study.governor", "clamp", "study.governor"),
    ("study.margin", 1.5, "study"),  # the controller refuses it: (0, 1]
    ("study.jerk_time", 0.0, "study.jerk_time"),
    ("vary.fcut", {"range": [1.0, 2.0]}, "vary.fcut"),
    ("vary.f_cut.range", [200.0, 20.0], "vary.f_cut.range"),
    ("vary.f_cut.range", [20.0, 20.0], "vary.f_cut.range"),
    ("vary.f_cut.range", [], "vary.f_cut.range"),
    ("vary.f_cut.range", [0.0, 20.0], "vary.f_cut.range"),
    ("vary.b0.scale", "log", "vary.b0.range"),  # log scale from 0
    ("vary.f_cut.scale", "cubic", "vary.f_cut.scale"),
    ("vary.damping_ratio", {"range": [0.5, 40.0]}, "vary.damping_ratio.range"),
    ("vary.f_cut.points", 4, "vary.f_cut.points"),  # points on a sobol design
    ("design.kind", "latin", "design.kind"),
    ("design.n", 0, "design.n"),
    ("design.n", 2.5, "design.n"),
    ("trajectories.builtin", ["wrist", "knee"], "trajectories.builtin"),
    ("trajectories.files", ["/no/such/file.npz"], "trajectories.files"),
    ("trajectories.random", {"n": 4, "sead": 1}, "trajectories.random.sead"),
    ("models.payload_kg", [], "models.payload_kg"),
    ("models.inertia_scale", [1.0, -1.0], "models.inertia_scale"),
    ("models.apply_to", "real", "models.apply_to"),  # needs nric
    ("sweep.batch_size", 0, "sweep.batch_size"),
    ("base.K", [1.0, 2.0], "base.K"),
    ("base.damping_ratio", 0.5, "base"),
])
def test_config_errors_name_the_key(path, value, key):
    with pytest.raises(ValueError, match=f"key '{key}'") as info:
        parse_study_config(_with(SWEEP, path, value))
    assert "\n" not in str(info.value)


def test_grid_needs_points_and_tune_excludes_design():
    grid = _with(SWEEP, "design", {"kind": "grid"})
    with pytest.raises(ValueError, match="key 'design.points'"):
        parse_study_config(grid)
    with pytest.raises(ValueError, match="key 'tune'"):
        parse_study_config({**SWEEP, "tune": {}})


def test_governor_reaches_the_controller_and_old_hashes_stay():
    cfg = parse_study_config(_with(SWEEP, "study.governor", "clip"))
    assert cfg.study.controller().governor == "clip"
    assert parse_study_config(SWEEP).study.controller().governor == "none"
    assert cfg.hash() != parse_study_config(SWEEP).hash()
    # a study saved before the governor existed keeps its hash, so `--resume` still finds its rows:
    # the config_hash column of the committed CPU frontier
    frontier = load_study_config(REPO / "studies" / "configs" / "frontier_cpu.toml")
    saved = pd.read_parquet(REPO / "studies" / "results" / "frontier_cpu" / "results.parquet", columns=["config_hash"])
    assert frontier.hash() == saved.config_hash.iloc[0] == "194b9d1bf4b2922a"


def test_margin_and_jerk_time_reach_the_controller():
    cfg = parse_study_config(_with(_with(_with(SWEEP, "study.governor", "jerk"), "study.margin", 0.8),
                                   "study.jerk_time", 0.02))
    c = cfg.study.controller()
    assert (c.governor, c.margin, c.jerk_time) == ("jerk", 0.8, 0.02)
    assert cfg.hash() != parse_study_config(_with(SWEEP, "study.governor", "jerk")).hash()
    default = parse_study_config(SWEEP).study.controller()
    assert (default.margin, default.jerk_time) == (mode("JD+CFS").margin, mode("JD+CFS").jerk_time)


def test_toml_files_parse(tmp_path):
    for name in ("frontier", "tune", "quick"):
        cfg = load_study_config(REPO / "studies" / "configs" / f"{name}.toml")
        assert cfg.kind == ("tune" if name == "tune" else "sweep")
    bad = tmp_path / "bad.toml"
    bad.write_text("[study\nmode = 1")
    with pytest.raises(ValueError, match="not valid TOML"):
        load_study_config(bad)


def test_designs():
    grid = parse_study_config(_with(_with(SWEEP, "design", {"kind": "grid", "points": 3}),
                                    "vary.b0.points", 4)).design
    x = design_points(grid)
    assert x.shape == (12, 2) and grid.size == 12
    np.testing.assert_allclose(np.unique(x[:, 0]), [20.0, 200.0, 2000.0])  # log axis
    np.testing.assert_allclose(np.unique(x[:, 1]), [0.0, 100 / 3, 200 / 3, 100.0])
    for kind in ("sobol", "uniform"):
        d = parse_study_config(_with(SWEEP, "design.kind", kind)).design
        a, b = design_points(d), design_points(d)
        np.testing.assert_array_equal(a, b)  # seeded
        assert a.shape == (8, 2) and np.all((a[:, 0] >= 20) & (a[:, 0] <= 2000) & (a[:, 1] <= 100))
        other = parse_study_config(_with(_with(SWEEP, "design.kind", kind), "design.seed", 4)).design
        assert not np.array_equal(a, design_points(other))


# ------------------------------------------------------------------------------------------------
# Sweeps
# ------------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> Path:
    """An uninterrupted sweep on one device."""
    out = tmp_path_factory.mktemp("sweep") / "ref"
    run_sweep(SWEEP, out, progress=False, trajectories=trajectories())
    return out


def test_rows_and_columns(reference):
    df = pd.read_parquet(reference / "results.parquet")
    assert len(df) == N_ROWS and list(df["row_id"]) == list(range(N_ROWS))
    assert len(list((reference / "parts").glob("part-*.parquet"))) == N_BATCHES
    expected = {"gain_set", "trajectory", "trajectory_id", "variant", "payload_kg", "inertia_scale", "f_cut",
                "b0", "gain_f_cut", "gain_b0", "gain_K_1", "gain_D_6", "fdc_jax_version", "config_hash", "seed",
                "device", "dtype"}
    for field in Metrics._fields:
        if field in ("qd_ratio", "qdd_ratio", "q_range_margin_deg", "tau_ratio"):  # per joint
            expected |= {f"{field}_{j}" for j in range(1, 7)}
        else:
            expected.add(field)
    assert expected <= set(df.columns), expected - set(df.columns)
    # Row order: (gain set, trajectory, variant), gain-major.
    np.testing.assert_array_equal(df["gain_set"], np.repeat(np.arange(8), 4))
    np.testing.assert_array_equal(df["trajectory"], np.tile(["near", "near", "far", "far"], 8))
    np.testing.assert_array_equal(df["inertia_scale"], np.tile([1.0, 1.25], 16))
    np.testing.assert_array_equal(df["f_cut"], df["gain_f_cut"])
    assert df["f_cut"].between(20, 2000).all() and df["dtype"].eq("float64").all()
    assert df["diverged"].dtype == bool and not df["diverged"].any()
    np.testing.assert_allclose(df[[f"qd_ratio_{j}" for j in range(1, 7)]].max(axis=1), df["qd_ratio_max"])
    # A heavier robot moves differently.
    assert not np.allclose(df["pos_err_rms_mm"][::2].to_numpy(), df["pos_err_rms_mm"][1::2].to_numpy())
    manifest = json.loads((reference / "manifest.json").read_text())
    assert manifest["complete"] and manifest["n_rows"] == N_ROWS and manifest["n_batches"] == N_BATCHES


def _script(tmp_path: Path) -> Path:
    """A sweep in a child process, slowed down around each part write so that kills land mid-run."""
    path = tmp_path / "child.py"
    path.write_text(textwrap.dedent(f"""
        import os, sys, time
        sys.path[:0] = [{str(Path(__file__).parent)!r}, {str(Path(__file__).parents[1])!r}]
        import jax
        from fdc_jax.common.devices import set_cpu_devices
        set_cpu_devices(sys.argv[3] if len(sys.argv) > 3 else 1)
        jax.config.update("jax_enable_x64", True)
        jax.config.update("jax_compilation_cache_dir", {os.environ["FDC_JAX_CACHE_DIR"]!r})
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
        jax.config.update("jax_persistent_cache_min_entry_size_bytes", -1)
        import fdc_jax.studies.sweep as sw
        from test_sweep import SWEEP, trajectories
        delay = float(sys.argv[2])
        if delay:
            write, replace = sw.write_part, os.replace
            def slow_write(*a, **k):
                time.sleep(delay)
                write(*a, **k)
            def slow_replace(src, dst):
                time.sleep(delay)
                replace(src, dst)
            sw.write_part, os.replace = slow_write, slow_replace
        sw.run_sweep(SWEEP, sys.argv[1], resume=True, progress=False, trajectories=trajectories())
    """))
    return path


def _parts(out: Path) -> int:
    return len(list((out / "parts").glob("part-*.parquet"))) if (out / "parts").is_dir() else 0


def _assert_same_rows(a: Path, b: Path, drop=()):
    x = pd.read_parquet(a / "results.parquet").drop(columns=list(drop))
    y = pd.read_parquet(b / "results.parquet").drop(columns=list(drop))
    pd.testing.assert_frame_equal(x, y, check_exact=True)


def test_killed_and_resumed_equals_uninterrupted(reference, tmp_path):
    out, script = tmp_path / "killed", _script(tmp_path)
    killed_at = []
    for parts, extra in ((1, 0.0), (3, 0.15), (4, 0.3)):
        proc = subprocess.Popen([sys.executable, str(script), str(out), "0.15"])
        deadline = time.time() + 120
        while _parts(out) < parts and proc.poll() is None and time.time() < deadline:
            time.sleep(0.005)
        time.sleep(extra)
        proc.kill()
        proc.wait()
        killed_at.append(_parts(out))
    assert killed_at[0] < N_BATCHES, f"the first run finished before it could be killed ({killed_at})"
    assert not (out / "results.parquet").exists() or killed_at[-1] == N_BATCHES
    rows_before = sum(len(pd.read_parquet(p)) for p in (out / "parts").glob("part-*.parquet"))
    run_sweep(SWEEP, out, resume=True, progress=False, trajectories=trajectories())
    _assert_same_rows(reference, out)
    # The resume ran exactly the rows the killed runs had not written, no row twice.
    assert json.loads((out / "manifest.json").read_text())["last_run"]["rows_run"] == N_ROWS - rows_before
    assert rows_before > 0, killed_at
    assert not list((out / "parts").glob(".*")), "temporary files left behind"


def test_corrupt_part_is_recomputed(reference, tmp_path):
    out = tmp_path / "corrupt"
    shutil.copytree(reference, out)
    part = out / "parts" / "part-000002.parquet"
    part.write_bytes(part.read_bytes()[: part.stat().st_size // 2])
    (out / "parts" / ".part-000003.parquet.999.tmp").write_bytes(b"half a file")
    (out / "results.parquet").unlink()
    run_sweep(SWEEP, out, resume=True, progress=False, trajectories=trajectories())
    _assert_same_rows(reference, out)
    last = json.loads((out / "manifest.json").read_text())["last_run"]
    assert last["rows_run"] == 6
    # the stages of the run, timed apart (paths built, compile, rollouts, Parquet written), from the process's start
    assert all(last[k] > 0 for k in ("paths_s", "compile_s", "run_s", "write_s")), last
    stages = sum(last[k] for k in ("started_s", "backend_s", "paths_s", "compile_s", "run_s", "write_s"))
    assert last["started_s"] > 0 and last["setup_s"] >= 0 and last["total_s"] == pytest.approx(
        stages + last["setup_s"]), last


def test_no_process_start_is_recorded_where_it_is_unknown(reference, tmp_path, monkeypatch):
    import fdc_jax.studies.sweep as sw
    monkeypatch.setattr(sw, "process_age", lambda: float("nan"))  # no /proc (macOS)
    out = tmp_path / "no_proc"
    shutil.copytree(reference, out)
    (out / "parts" / "part-000001.parquet").unlink()
    (out / "results.parquet").unlink()
    run_sweep(SWEEP, out, resume=True, progress=False, trajectories=trajectories())
    _assert_same_rows(reference, out)
    last = json.loads((out / "manifest.json").read_text())["last_run"]  # strict JSON: no NaN written
    assert last["started_s"] is None and "total_s" not in last and last["run_s"] > 0, last


def test_four_devices_equal_one(reference, tmp_path):
    out = tmp_path / "sharded"
    subprocess.run([sys.executable, str(_script(tmp_path)), str(out), "0", "4"], check=True, timeout=300)
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["device"].endswith("x4") and manifest["padded_batch_rows"] == 8
    _assert_same_rows(reference, out, drop=("device",))


def test_existing_results_are_protected(reference, tmp_path):
    with pytest.raises(ValueError, match="not empty"):
        run_sweep(SWEEP, reference, progress=False, trajectories=trajectories())
    out = tmp_path / "done"
    shutil.copytree(reference, out)
    run_sweep(SWEEP, out, resume=True, progress=False, trajectories=trajectories())  # nothing to do
    assert json.loads((out / "manifest.json").read_text())["last_run"]["rows_run"] == 0
    _assert_same_rows(reference, out)
    with pytest.raises(ValueError, match="config_hash"):
        run_sweep(_with(SWEEP, "design.seed", 4), out, resume=True, progress=False, trajectories=trajectories())
    strange = tmp_path / "strange"
    strange.mkdir()
    (strange / "notes.txt").write_text("mine")
    with pytest.raises(ValueError, match="no manifest"):
        run_sweep(SWEEP, strange, resume=True, progress=False, trajectories=trajectories())


def test_out_dir_checked_before_compute(tmp_path, monkeypatch):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(OSError, match="not writable"):
        run_sweep(SWEEP, blocker / "out", progress=False, trajectories=trajectories())
    monkeypatch.setattr(shutil, "disk_usage", lambda p: shutil._ntuple_diskusage(1, 1, 1))
    with pytest.raises(OSError, match="MiB free"):
        run_sweep(SWEEP, tmp_path / "full", progress=False, trajectories=trajectories())


def test_payload_needs_a_payload_body(tmp_path):
    cfg = _with(SWEEP, "models", {"payload_kg": [0.0, 2.0]})
    with pytest.raises(ValueError, match="models.payload_kg"):
        run_sweep(cfg, tmp_path / "out", progress=False, trajectories=trajectories())


def test_diverged_rows_flagged_and_excluded(tmp_path, monkeypatch):
    """The explicit-Euler PD of eq. (22) diverges at high stiffness (Fig. 4): rows kept and flagged."""
    cfg = {"study": {"mode": "FDC", "duration": 0.1},
           "base": {"K": [1e3, 1e3, 1e3, 33.3, 33.3, 33.3], "damping_ratio": 100.0},
           "design": {"kind": "grid", "points": 4}, "vary": {"k_scale": {"range": [1.0, 1000.0], "scale": "log"}},
           "trajectories": {"builtin": ["wrist"]}, "sweep": {"batch_size": 3}}
    lowered = []
    batch = sweep.sweep_batch

    class Counting:
        def lower(self, *a, **k):
            lowered.append(1)
            return batch.lower(*a, **k)
    monkeypatch.setattr(sweep, "sweep_batch", Counting())
    df = pd.read_parquet(run_sweep(cfg, tmp_path / "out", progress=False,
                                   trajectories={"near": wrist_line(q5_end_deg=-85.0)}))
    assert len(lowered) == 1  # one compile for the 2 batches
    assert not df["diverged"][0] and df["diverged"][1:].all()
    assert df["diverged_at_s"][1:].notna().all() and np.isnan(df["diverged_at_s"][0])
    s = summarize(df)
    assert s.attrs["n_diverged"] == 3 and list(s["n_diverged"]) == [0, 1, 1, 1]
    assert np.isclose(s["pos_err_rms_mm_mean"][0], df["pos_err_rms_mm"][0])
    assert s["pos_err_rms_mm_mean"][1:].isna().all()  # never averaged in
    assert not s["feasible"][1:].any()
