"""Test session setup: float64, JAX's persistent compilation cache, hypothesis profiles, and the
two Indy7 robots.

Compilation dominates the test time, so the cache directory (``$FDC_JAX_CACHE_DIR``, default
``~/.cache/fdc_jax/jax-<jax>-<jaxlib>-<mujoco>``, outside the clone: `jax_cache.py`) keeps every
compiled program, however small, between runs. The suite passes with it empty.

Under CI (``CI=true``) hypothesis runs the "ci" profile: derandomized (the examples follow from
each test's code, so a CI failure reproduces locally with ``CI=true``), no deadline (a shared
2-core machine's timing is noise) and no example database; and a skipped test fails.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import jax
from hypothesis import settings

from jax_cache import default_cache_dir
import xla_maps

REPO = Path(__file__).resolve().parents[1]
# Test modules share helpers across the layer folders (e.g. the MuJoCo C references of
# model/test_robot.py): every folder is importable by module name.
sys.path[:0] = [str(p) for p in sorted(Path(__file__).resolve().parent.iterdir()) if p.is_dir()
                and not p.name.startswith((".", "_"))]

jax.config.update("jax_enable_x64", True)
# Set for the child processes too (the CLI and the scripts the tests start read it).
os.environ["FDC_JAX_CACHE_DIR"] = os.environ.get("FDC_JAX_CACHE_DIR") or str(default_cache_dir())
# The refinements `fdc-jax gains` and `simulate` cache (fdc_jax.cli.gains): one folder per test process,
# never the user's, so that a test computes what it checks (child processes inherit it)
import atexit  # noqa: E402
import shutil  # noqa: E402
import tempfile  # noqa: E402
os.environ["FDC_JAX_GAINS_CACHE"] = tempfile.mkdtemp(prefix="fdc_jax_gains_")
atexit.register(shutil.rmtree, os.environ["FDC_JAX_GAINS_CACHE"], ignore_errors=True)  # leaves no folder behind
jax.config.update("jax_compilation_cache_dir", os.environ["FDC_JAX_CACHE_DIR"])
jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
jax.config.update("jax_persistent_cache_min_entry_size_bytes", -1)

settings.register_profile("ci", derandomize=True, deadline=None, database=None, print_blob=True)
settings.register_profile("dev", deadline=None)
settings.load_profile("ci" if os.environ.get("CI", "").lower() == "true" else "dev")

import pytest  # noqa: E402

from fdc_jax.model.robot import NOMINAL_MODEL, REAL_MODEL, Robot, load_robot  # noqa: E402

# CPU seconds each of the longest test files takes with the compilation cache warm, as `.ci/run` keeps it
# (`.ci/run`'s pytest line with `PYTEST_ADDOPTS="-p cputime"`, tests/cputime.py, 2-core CPU, commit 73faa41;
# files of 10 s and more). `.ci/run` deals work units to the xdist workers in collection order
# (`--dist loadgroup --no-loadscope-reorder`), so the longest go first: a long unit dealt last
# would run alone while the other worker sits idle. Units not listed keep their order after these.
LONGEST_FILES = {
    "paper/test_reproduce.py": 78, "studies/test_tune.py": 76, "studies/test_tune_checkpoint.py": 63,
    "sim/test_precision.py": 59, "test_notebooks.py": 50, "cli/test_cli.py": 45, "model/test_robot.py": 35,
    "model/test_arms.py": 33, "control/test_constraint.py": 33, "studies/test_compare_tuners.py": 32,
    "test_devices.py": 32, "studies/test_sweep.py": 32, "studies/test_sweep_peer_killed.py": 31,
    "studies/test_sweep_distributed.py": 24, "studies/test_holdout.py": 23, "control/test_governor.py": 22,
    "control/test_fdc.py": 20, "control/test_baselines.py": 18, "cli/test_gains_cli.py": 18,
    "studies/test_sizing_refine.py": 15, "test_reliability.py": 14, "sim/test_precision_cli.py": 13,
    "sim/test_unroll.py": 13, "common/test_scalarize.py": 13, "studies/test_batch_memory.py": 12,
}
# Files whose tests share session fixtures run as one xdist work unit (one process computes them
# once): the hard paths of tests/control/hard_cases.py.
SHARED_GROUPS = {"control/test_constraint.py": "control/hard_cases", "control/test_governor.py": "control/hard_cases"}
# The files that load Pinocchio (the peers extra) or Drake (the drake extra) run as one work unit, dealt
# last: XLA's CPU compiler has crashed in worker processes that had Pinocchio's libraries loaded and went
# on compiling (Drake's native libraries are kept with them as a precaution).
PINOCCHIO_FILES = ("model/test_pinocchio_model.py", "control/test_qp_peers.py", "control/test_peer_pinocchio.py",
                   "control/test_peers_cli.py", "control/test_qp_peers_real.py", "model/test_drake_model.py",
                   "control/test_drake_peer.py", "test_ci.py")
SHARED_GROUPS.update({rel: "pinocchio" for rel in PINOCCHIO_FILES})
LAST = -10**6  # the weight that deals a group after every other


def _rel(item) -> str:
    return Path(str(item.fspath)).resolve().relative_to(Path(__file__).resolve().parent).as_posix()


def pytest_collection_modifyitems(config, items):
    """Each file is an xdist group (`--dist loadgroup`), or the group of `SHARED_GROUPS` it shares;
    the groups longest first (a stable sort, so every worker collects the same order)."""
    group = {rel: SHARED_GROUPS.get(rel, rel) for rel in {_rel(item) for item in items}}
    weight: dict[str, int] = {}
    for rel, g in group.items():
        weight[g] = weight.get(g, 0) + LONGEST_FILES.get(rel, 0) + (LAST if g == "pinocchio" else 0)
    items.sort(key=lambda item: -weight[group[_rel(item)]])
    if config.pluginmanager.hasplugin("xdist"):
        for item in items:
            item.add_marker(pytest.mark.xdist_group(group[_rel(item)]))


_last_file = [None]


def pytest_runtest_setup(item):
    """Before the first test of each file: clear JAX's caches if this process nears the kernel's
    limit on memory maps, at which XLA's CPU compiler segfaults (tests/xla_maps.py)."""
    if item.fspath != _last_file[0]:
        _last_file[0] = item.fspath
        xla_maps.release_if_near_limit()


def pytest_sessionfinish(session):
    xla_maps.report()


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    """Under CI (``CI=true``) a skipped test fails: `.ci/run` installs every extra the tests use, so
    a skip there would hide a test that never ran."""
    report = (yield).get_result()
    if os.environ.get("CI", "").lower() == "true" and report.skipped and not hasattr(report, "wasxfail"):
        reason = report.longrepr[2] if isinstance(report.longrepr, tuple) else str(report.longrepr)
        report.outcome, report.longrepr = "failed", f"skipped under CI ({reason}): CI must run every test"


@pytest.fixture(scope="session")
def nominal() -> Robot:
    """models/indy7.xml in float64: the nominal plant."""
    return load_robot(NOMINAL_MODEL)


@pytest.fixture(scope="session")
def real() -> Robot:
    """models/indy7_real.xml in float64: the real plant (other inertias, friction, armature, payload)."""
    return load_robot(REAL_MODEL)


@pytest.fixture(scope="session")
def shared_dir() -> Path:
    """The read-only reference folder: ``$FDC_JAX_SHARED``, else ``shared/`` beside the repository."""
    path = Path(os.environ.get("FDC_JAX_SHARED", REPO.parent / "shared"))
    if not (path / "reference" / "indy7").is_dir():
        message = f"reference data not found at {path}/reference/indy7 (set FDC_JAX_SHARED)"
        if os.environ.get("CI", "").lower() == "true":  # CI must compare with the reference, not skip
            pytest.fail(message)
        pytest.skip(message)
    return path
