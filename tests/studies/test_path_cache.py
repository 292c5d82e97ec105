"""The sweep's path cache: a hit returns the built paths bit for bit; anything they depend on changes the key."""

from __future__ import annotations

import dataclasses
import subprocess
import sys
from pathlib import Path

import jax
import numpy as np
import pytest

from fdc_jax.control.limits import make_limits
from fdc_jax.studies import path_cache
from fdc_jax.studies.config import Study, TrajectorySpec
from fdc_jax.studies.designs import load_trajectories, model_variant, stack_trajectories, study_robot, trajectory_digest

DT, DURATION = 0.0005, 0.05
SPEC = TrajectorySpec(builtin=("wrist",), random_n=1, random_seed=3)


@pytest.fixture(scope="module")
def robot():
    return study_robot(Study())


def _counting(spec, robot, calls):
    def build():
        calls.append(1)
        return load_trajectories(spec, DT, DURATION, robot)
    return build


def test_hit_returns_the_built_paths_bit_for_bit(robot, tmp_path):
    calls = []
    built, hit = path_cache.cached_trajectories(SPEC, DT, DURATION, robot, None, _counting(SPEC, robot, calls), tmp_path)
    read, hit2 = path_cache.cached_trajectories(SPEC, DT, DURATION, robot, None, _counting(SPEC, robot, calls), tmp_path)
    assert (hit, hit2, len(calls)) == (False, True, 1)
    assert list(read) == list(built) == ["wrist", "random-3-0"]
    for name in built:
        for a, b in zip(built[name], read[name]):
            assert a.dtype == b.dtype and np.array_equal(a, b)
    digest = lambda t: trajectory_digest(stack_trajectories(t, DT, np.float64))
    assert digest(read) == digest(built)


def test_a_corrupt_entry_is_built_again(robot, tmp_path):
    calls = []
    path_cache.cached_trajectories(SPEC, DT, DURATION, robot, None, _counting(SPEC, robot, calls), tmp_path)
    (entry,) = tmp_path.glob("*.npz")
    entry.write_bytes(entry.read_bytes()[:1000])
    _, hit = path_cache.cached_trajectories(SPEC, DT, DURATION, robot, None, _counting(SPEC, robot, calls), tmp_path)
    assert not hit and len(calls) == 2
    _, hit = path_cache.cached_trajectories(SPEC, DT, DURATION, robot, None, _counting(SPEC, robot, calls), tmp_path)
    assert hit and len(calls) == 2  # rewritten whole


def test_no_cache_folder_builds_every_time(robot, monkeypatch):
    base = jax.config.jax_compilation_cache_dir  # the folder follows JAX's compilation cache
    assert path_cache.cache_folder() == (Path(base) / "fdc_paths" if base else None)
    monkeypatch.setattr(path_cache, "cache_folder", lambda: None)  # as where no compilation cache is configured
    calls = []
    for _ in range(2):
        _, hit = path_cache.cached_trajectories(SPEC, DT, DURATION, robot, None, _counting(SPEC, robot, calls))
        assert not hit
    assert len(calls) == 2


def test_key_changes_with_everything_the_paths_depend_on(robot, tmp_path):
    key = lambda spec=SPEC, dt=DT, duration=DURATION, r=robot, limits=None: path_cache.path_key(
        spec, dt, duration, r, limits)
    f = tmp_path / "path.npz"
    f.write_bytes(b"one")
    with_file = dataclasses.replace(SPEC, files=(str(f),))
    before = key(with_file)
    f.write_bytes(b"two")
    variants = [key(), key(dataclasses.replace(SPEC, random_seed=4)), key(dataclasses.replace(SPEC, random_n=2)),
                key(dataclasses.replace(SPEC, builtin=("elbow",))), key(dt=0.001), key(duration=0.1),
                key(r=model_variant(robot, 0.0, 1.1, False, True)), key(r=dataclasses.replace(robot, site="flange")),
                key(limits=make_limits([100.0] * 6, [1000.0] * 6)), before, key(with_file)]
    with jax.enable_x64(not jax.config.jax_enable_x64):  # the other precision builds other arrays
        variants.append(key())
    assert len(set(variants)) == len(variants)
    assert key() == key()


def test_key_is_the_same_in_another_process(robot):
    code = (f"import jax; jax.config.update('jax_enable_x64', {jax.config.jax_enable_x64}); "
            "from fdc_jax.studies import path_cache; from fdc_jax.studies.designs import study_robot; "
            "from fdc_jax.studies.config import Study, TrajectorySpec; "
            "print(path_cache.path_key(TrajectorySpec(builtin=('wrist',), random_n=1, random_seed=3), "
            f"{DT}, {DURATION}, study_robot(Study()), None))")
    other = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=120)
    assert other.stdout.split()[-1] == path_cache.path_key(SPEC, DT, DURATION, robot, None)


def test_prune_keeps_the_entries_used_last_within_the_size(tmp_path):
    import os
    for i, name in enumerate("abcd"):  # a oldest ... d newest, 1,000 bytes each
        (tmp_path / f"{name}.npz").write_bytes(b"x" * 1000)
        os.utime(tmp_path / f"{name}.npz", (1_000_000 + i, 1_000_000 + i))
    os.utime(tmp_path / "a.npz", (2_000_000, 2_000_000))  # a read last: the newest use
    (tmp_path / "b.npz").write_bytes(b"x" * 400)
    os.utime(tmp_path / "b.npz", (1_000_001, 1_000_001))  # small: fits once c is gone
    removed = path_cache.prune(tmp_path, max_bytes=2500)
    assert [p.name for p in removed] == ["c.npz"]
    assert sorted(p.name for p in tmp_path.glob("*.npz")) == ["a.npz", "b.npz", "d.npz"]
    path_cache.prune(tmp_path, max_bytes=2000)
    assert sorted(p.name for p in tmp_path.glob("*.npz")) == ["a.npz", "d.npz"]
    assert [p.name for p in path_cache.prune(tmp_path, max_bytes=10)] == ["d.npz"]  # the newest always stays
    assert [p.name for p in tmp_path.glob("*.npz")] == ["a.npz"]


def test_a_hit_marks_the_entry_used(robot, tmp_path):
    import os
    path_cache.cached_trajectories(SPEC, DT, DURATION, robot, None, _counting(SPEC, robot, []), tmp_path)
    (entry,) = tmp_path.glob("*.npz")
    os.utime(entry, (1_000_000, 1_000_000))
    _, hit = path_cache.cached_trajectories(SPEC, DT, DURATION, robot, None, _counting(SPEC, robot, []), tmp_path)
    assert hit and entry.stat().st_mtime > 1_000_000


def test_an_arm_the_key_cannot_hash_is_built_not_failed(robot, tmp_path):
    odd = dataclasses.replace(robot, notes=(object(),))  # its repr holds an address
    with pytest.raises(TypeError, match="cannot hash"):
        path_cache.path_key(SPEC, DT, DURATION, odd, None)
    calls = []
    _, hit = path_cache.cached_trajectories(SPEC, DT, DURATION, odd, None, _counting(SPEC, robot, calls), tmp_path)
    assert not hit and calls == [1] and not list(tmp_path.glob("*.npz"))


def test_a_study_reads_its_sets_back_bit_for_bit(robot, tmp_path, monkeypatch):
    """`fdc-jax study`'s training and held-out sets: built once, then read, with the same digests
    (which its resume checks), names and payloads; other settings build their own."""
    from fdc_jax.control.limits import paper_limits
    from fdc_jax.studies import study
    from fdc_jax.studies.study_settings import make_settings
    monkeypatch.setattr(path_cache, "cache_folder", lambda: tmp_path)
    calls = []
    monkeypatch.setattr(study, "_build_paths", lambda *a, f=study._build_paths: calls.append(1) or f(*a))
    s = make_settings(quick=True)
    built, read = (study.study_paths(robot, paper_limits(), s) for _ in range(2))
    assert len(calls) == 1 and len(list(tmp_path.glob("*.npz"))) == 1
    for part in ("train", "holdout"):
        assert trajectory_digest(getattr(read, part)) == trajectory_digest(getattr(built, part))
    assert (read.train_names, read.holdout_names) == (built.train_names, built.holdout_names)
    assert built.train_names[-1] == "figure-eight" and len(built.holdout_names) == s.n_holdout + 1
    np.testing.assert_array_equal(read.payloads, built.payloads)
    study.study_paths(robot, paper_limits(), dataclasses.replace(s, seed=1))
    assert len(calls) == 2
