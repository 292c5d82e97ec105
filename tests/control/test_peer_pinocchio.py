"""The Pinocchio peer (`fdc_jax.sim.pinocchio_peer`, run by benchmarks/peer_pinocchio.py): its robot
terms against MuJoCo C, and its clean skip when Pinocchio (the optional `bench` extra) is not
installed. The reference URDF is shared data: under CI its absence fails the comparison
(tests/conftest.py `shared_dir`)."""

from __future__ import annotations

import runpy
from pathlib import Path

import numpy as np
import pytest

from fdc_jax.sim import numpy_peer as peer_numpy

SCRIPT = Path(__file__).resolve().parents[2] / "benchmarks" / "peer_pinocchio.py"


@pytest.fixture()
def peer_pinocchio():
    """`fdc_jax.sim.pinocchio_peer`, imported by the test (it imports Pinocchio): not at collection."""
    from fdc_jax.sim import pinocchio_peer
    return pinocchio_peer

_TOL = 1e-10  # every term, Pinocchio on the reference URDF vs MuJoCo C on models/indy7.xml


def test_terms_match_mujoco_c(shared_dir, peer_pinocchio):
    """Skips only without Pinocchio (the optional `bench` extra, which .ci/run installs); the reference
    URDF follows the shared-data rule of `shared_dir`: missing under CI is a failure, not a skip."""
    if peer_pinocchio.pin is None:
        pytest.skip(peer_pinocchio.SKIP_MESSAGE)
    urdf = shared_dir / "reference" / "indy7" / "indy7_nomesh.urdf"
    assert urdf.is_file(), f"reference URDF missing: {urdf}"
    pt, mt = peer_pinocchio.PinocchioTerms(urdf), peer_numpy.MujocoTerms()
    rng = np.random.default_rng(3)
    for _ in range(10):
        q, qd = rng.uniform(-2.5, 2.5, 6), rng.uniform(-2.0, 2.0, 6)
        a, b = pt(q, qd), mt(q, qd)
        for field in a._fields:
            np.testing.assert_allclose(getattr(a, field), getattr(b, field), rtol=0, atol=_TOL, err_msg=field)


def test_skips_with_one_line_without_pinocchio(monkeypatch, capsys, peer_pinocchio):
    monkeypatch.setattr(peer_pinocchio, "pin", None)
    runpy.run_path(str(SCRIPT), run_name="peer_pinocchio")["main"](["--steps", "10"])
    out = capsys.readouterr().out.strip().splitlines()
    assert out == [peer_pinocchio.SKIP_MESSAGE]
    with pytest.raises(ImportError):
        peer_pinocchio.PinocchioTerms()
