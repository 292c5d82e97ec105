"""Tuning survives kill -9: `fdc-jax tune --resume` ends with the files of an uninterrupted run
(parameters, optimiser state, multipliers, history, data order); per-path constraints and the
smooth maximum over paths combine as documented."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import tomllib
from pathlib import Path

import jax.numpy as jnp
import numpy as np
import pytest

from fdc_jax.studies.tune_objective import Multipliers, combine_terms
from fdc_jax.studies.tune_checkpoint import CHECKPOINT, checkpoint_step
from fdc_jax.studies.tune_run import run_tune

REPO = Path(__file__).resolve().parents[2]
# Three epochs of two one-path steps, augmented Lagrangian with a multiplier per path, on two
# Fig. 8 lines compressed to 0.1 s (the CLI reads its trajectories from the config).
CONFIG = """
[study]
name = "resume"
duration = 0.1
[base]
f_cut = 60.0
[tune]
params = ["f_cut", "b0", "a"]
epochs = 3
batch_size = 1
chunk = 20
learning_rate = 0.05
constraint = "augmented_lagrangian"
aggregate = "per_path"
penalty = 10.0
pos_ref_mm = 1.0
rot_ref_deg = 1.0
[train]
builtin = ["wrist", "shoulder"]
[holdout]
builtin = ["elbow"]
"""
N_STEPS = 6


def _child(tmp_path: Path) -> Path:
    """`fdc-jax tune` in a child process that SIGKILLs itself at its `KILL_AT`-th checkpoint save:
    just after it (`KILL_HOW=after`) or halfway through writing it (`KILL_HOW=during`). A kill at a
    chosen save, not after a sleep: the test waits for nothing."""
    path = tmp_path / "child.py"
    path.write_text(textwrap.dedent("""
        import io, os, signal, sys
        import numpy as np
        import fdc_jax.studies.tune_checkpoint as tc
        import fdc_jax.studies.tune_run as tr
        at, how, saves = int(os.environ.get("KILL_AT", "0")), os.environ.get("KILL_HOW", "after"), [0]
        save, savez = tr.save_checkpoint, np.savez

        def half_savez(f, **arrays):  # the write is cut off: half the bytes reach the temporary file
            buf = io.BytesIO()
            savez(buf, **arrays)
            f.write(buf.getvalue()[: len(buf.getvalue()) // 2])
            f.flush()
            os.kill(os.getpid(), signal.SIGKILL)

        def killing_save(*a, **k):
            saves[0] += 1
            if saves[0] == at and how == "during":
                tc.np = type(sys)("np_cut")
                tc.np.__dict__.update(np.__dict__, savez=half_savez)
            save(*a, **k)
            if saves[0] == at:
                os.kill(os.getpid(), signal.SIGKILL)  # no handler runs
        tr.save_checkpoint = killing_save
        from fdc_jax.cli import main
        sys.exit(main(sys.argv[1:]))
    """))
    return path


def _tune(child: Path, cfg: Path, out: Path, *extra, kill_at: int = 0, how: str = "after") -> int:
    env = {**os.environ, "PYTHONPATH": str(REPO), "KILL_AT": str(kill_at), "KILL_HOW": how}
    return subprocess.run([sys.executable, str(child), "tune", str(cfg), "--out", str(out), "--no-progress", *extra],
                          env=env, cwd=REPO, timeout=900).returncode


def test_killed_and_resumed_equals_uninterrupted(tmp_path):
    """SIGKILL halfway through writing the second checkpoint save (the first save stays whole: a kill
    just after a save leaves the same state), then resume to the end: the files of an uninterrupted run
    (in this process, from the same file), bit for bit."""
    cfg, child = tmp_path / "resume.toml", _child(tmp_path)
    cfg.write_text(CONFIG)
    ref = tmp_path / "ref"
    run_tune(cfg, ref, progress=False)
    out = tmp_path / "killed"
    assert _tune(child, cfg, out, kill_at=2, how="during") == -signal.SIGKILL
    assert checkpoint_step(out / CHECKPOINT) == 1  # the cut-off write of step 2 never replaced it
    assert list(out.glob(f".{CHECKPOINT}.*.tmp")), "the kill did not land inside the write"
    assert _tune(child, cfg, out, "--resume") == 0
    for name in ("gains.json", "history.csv", "holdout.csv"):
        assert (out / name).read_bytes() == (ref / name).read_bytes(), name
    with np.load(out / CHECKPOINT) as a, np.load(ref / CHECKPOINT) as b:
        assert a.files == b.files
        for k in a.files:
            np.testing.assert_array_equal(a[k], b[k], err_msg=k)


def test_checkpoint_needs_resume_and_the_same_config(tmp_path):
    data = tomllib.loads(CONFIG)
    data["tune"]["epochs"] = 1
    run_tune(data, tmp_path, progress=False)
    with pytest.raises(ValueError, match="--resume"):
        run_tune(data, tmp_path, progress=False)
    other = {**data, "tune": {**data["tune"], "learning_rate": 0.01}}
    with pytest.raises(ValueError, match="another config"):
        run_tune(other, tmp_path, progress=False, resume=True)


def test_a_missing_or_corrupt_checkpoint_is_a_clear_error_and_nothing_is_overwritten(tmp_path):
    data = tomllib.loads(CONFIG)
    data["tune"]["epochs"] = 1
    with pytest.raises(ValueError, match="does not exist"):  # --resume with nothing to resume
        run_tune(data, tmp_path / "empty", progress=False, resume=True)
    out = tmp_path / "run"
    run_tune(data, out, progress=False)
    whole = (out / CHECKPOINT).read_bytes()
    for broken in (whole[: len(whole) // 2], b"", b"not a checkpoint"):  # truncated, empty, foreign
        (out / CHECKPOINT).write_bytes(broken)
        with pytest.raises(ValueError, match="not a readable tuning checkpoint"):
            run_tune(data, out, progress=False, resume=True)
        assert (out / CHECKPOINT).read_bytes() == broken  # left as found, for the user to inspect
        assert checkpoint_step(out / CHECKPOINT) == 0


def _terms():
    rng = np.random.default_rng(0)
    t = jnp.asarray(np.abs(rng.normal(size=(5, 3))))
    return t, jnp.asarray([True, True, False, True, True])


def test_per_path_penalty_and_cotangent():
    t, ok = _terms()
    lam = jnp.asarray(np.random.default_rng(1).uniform(0, 2, (5, 2)))
    mult = Multipliers(lam, jnp.asarray(3.0))
    loss, aux, cot = combine_terms(t, ok, mult, "per_path")
    w = np.asarray(ok) / 4.0
    tt = np.asarray(t)
    expect = np.sum(w * (tt[:, 0] + np.sum(np.asarray(lam) * tt[:, 1:], 1) + 1.5 * np.sum(tt[:, 1:] ** 2, 1)))
    assert float(loss) == pytest.approx(expect, rel=1e-12)
    np.testing.assert_allclose(np.asarray(aux.violation), tt[np.asarray(ok), 1:].max(axis=0))
    fd = np.zeros_like(tt)
    for i in range(5):
        for j in range(3):
            h = np.zeros_like(tt)
            h[i, j] = 1e-6
            fd[i, j] = (float(combine_terms(t + h, ok, mult, "per_path")[0]) - float(combine_terms(t - h, ok, mult, "per_path")[0])) / 2e-6
    np.testing.assert_allclose(np.asarray(cot), fd, rtol=1e-6, atol=1e-9)
    assert np.all(np.asarray(cot)[2] == 0)  # the masked member gets no gradient


def test_smooth_max_is_near_the_max():
    t, ok = _terms()
    mult = Multipliers(jnp.zeros(2), jnp.asarray(0.0))
    g = np.asarray(combine_terms(t, ok, mult, "max", temperature=1e4)[1].violation)
    np.testing.assert_allclose(g, np.asarray(t)[np.asarray(ok), 1:].max(axis=0), atol=1e-3)
    g_mean = np.asarray(combine_terms(t, ok, mult, "mean")[1].violation)
    assert np.all(np.asarray(combine_terms(t, ok, mult, "max", temperature=1.0)[1].violation) >= g_mean - 1e-12)


def test_tail_term_is_the_cvar_of_the_peak_ratios():
    """tail = (alpha, target, w): L += w (mean of the worst ceil(alpha n) r_k - target)+, the masked
    member ranking last; its cotangent is w / k on the members of the tail, and 0 where the tail is
    under the target."""
    t3, ok = _terms()
    r = jnp.asarray([0.97, 0.90, 5.0, 0.99, 0.80])  # member 2 is masked out: its 5.0 does not count
    t = jnp.concatenate([t3, r[:, None]], axis=1)
    mult = Multipliers(jnp.full((5, 2), 2.0), jnp.asarray(0.0))
    base = float(combine_terms(t3, ok, mult, "per_path")[0])
    loss, _, cot = combine_terms(t, ok, mult, "per_path", tail=(0.4, 0.95, 10.0))  # ceil(0.4 x 5) = 2: 0.99, 0.97
    assert float(loss) == pytest.approx(base + 10.0 * ((0.99 + 0.97) / 2 - 0.95), rel=1e-12)
    np.testing.assert_allclose(np.asarray(cot)[:, 3], [5.0, 0.0, 0.0, 5.0, 0.0], atol=1e-12)
    loss, _, cot = combine_terms(t, ok, mult, "mean", tail=(0.4, 1.0, 10.0))  # under the target: no cost
    assert float(loss) == pytest.approx(float(combine_terms(t3, ok, mult, "mean")[0]), rel=1e-12)
    assert np.all(np.asarray(cot)[:, 3] == 0)
