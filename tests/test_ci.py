"""Under CI (CI=true) the reference-URDF comparisons fail when the reference data is missing; locally
they skip with a message."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("ci, outcome", [("true", "2 errors"), ("", "2 skipped")])
def test_missing_reference_data_fails_under_ci(tmp_path, ci, outcome):
    env = {**os.environ, "CI": ci, "FDC_JAX_SHARED": str(tmp_path / "absent")}
    res = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "tests/model/test_robot.py",
                          "-k", "reference_urdf"], cwd=REPO, env=env, capture_output=True, text=True, timeout=600)
    assert outcome in res.stdout, res.stdout[-2000:]
    assert (res.returncode != 0) == (ci == "true"), res.stdout[-2000:]


@pytest.mark.parametrize("ci, outcome", [("true", "1 error"), ("", "1 skipped")])
def test_missing_reference_urdf_fails_the_pinocchio_check_under_ci(tmp_path, ci, outcome):
    pytest.importorskip("pinocchio", reason="the optional peers extra (.ci/run installs it)")
    env = {**os.environ, "CI": ci, "FDC_JAX_SHARED": str(tmp_path / "absent")}
    res = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                          "tests/control/test_peer_pinocchio.py", "-k", "terms_match"], cwd=REPO, env=env,
                         capture_output=True, text=True, timeout=600)
    assert outcome in res.stdout, res.stdout[-2000:]
    assert (res.returncode != 0) == (ci == "true"), res.stdout[-2000:]
