"""The robot terms of the nominal FDC step's NumPy peer from Pinocchio's C++ dynamics.

The second Python peer of the benchmarks, beside `fdc_jax.sim.numpy_peer` (MuJoCo C): the same step,
the same NumPy impedance (`numpy_peer.peer_rollout`), with the robot terms from Pinocchio
(`computeAllTerms` for M, C qdot + g and the joint Jacobians, `computeGeneralizedGravity`, and the
classical acceleration of the tcp frame at qddot = 0 for Jdot qdot). It loads the reference URDF
the models were built from (`shared/reference/indy7/indy7_nomesh.urdf`, or `$FDC_JAX_SHARED`;
Pinocchio's MJCF reader does not read models/indy7.xml's body frames the way MuJoCo does) and
copies the armature of models/indy7.xml into it; it first prints the largest difference of any
term against MuJoCo C (`check_against_mujoco`). Pinocchio is the optional `bench` extra
(`pip install -e .[bench]`): without it, or without the URDF, `unavailable` says why in one line
(benchmarks/peer_pinocchio.py then prints it and exits 0).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from fdc_jax.sim import numpy_peer
from fdc_jax.sim.numpy_peer import PeerTerms

try:
    import pinocchio as pin
except ImportError:  # the optional `bench` extra
    pin = None

SKIP_MESSAGE = "peer_pinocchio: skipped, Pinocchio is not installed (pip install -e .[bench])"
REPO = Path(__file__).resolve().parents[2]
URDF = Path(os.environ.get("FDC_JAX_SHARED", REPO.parent / "shared")) / "reference" / "indy7" / "indy7_nomesh.urdf"


def unavailable() -> str | None:
    """Why this peer cannot run here (one line), or None."""
    if pin is None:
        return SKIP_MESSAGE
    if not URDF.is_file():
        return f"peer_pinocchio: skipped, no reference URDF at {URDF}"
    return None


class PinocchioTerms:
    """Robot terms at (q, qd) from Pinocchio, the interface of `numpy_peer.MujocoTerms`."""

    def __init__(self, urdf=URDF, site: str = numpy_peer.SITE):
        if unavailable():
            raise ImportError(unavailable())
        import mujoco

        self.model = pin.buildModelFromUrdf(str(urdf))
        mj = mujoco.MjModel.from_xml_path(str(numpy_peer.NOMINAL_MODEL))
        self.model.armature = np.asarray(mj.dof_armature, dtype=float)
        if not self.model.existFrame(site, pin.BODY):
            raise ValueError(f"site: no body frame named {site!r} in {urdf}")
        self.frame = self.model.getFrameId(site, pin.BODY)
        self.data = self.model.createData()
        self.nv = self.model.nv
        self._zero = np.zeros(self.nv)

    def __call__(self, q: np.ndarray, qd: np.ndarray) -> PeerTerms:
        m, d, f = self.model, self.data, self.frame
        pin.computeAllTerms(m, d, q, qd)  # M (upper triangle), nle = C qd + g, joint Jacobians, kinematics
        M = np.triu(d.M) + np.triu(d.M, 1).T
        g = pin.computeGeneralizedGravity(m, d, q).copy()
        C_qd = d.nle - g
        pin.updateFramePlacements(m, d)
        J = pin.getFrameJacobian(m, d, f, pin.LOCAL_WORLD_ALIGNED)
        pin.forwardKinematics(m, d, q, qd, self._zero)  # accelerations at qddot = 0
        acc = pin.getFrameClassicalAcceleration(m, d, f, pin.LOCAL_WORLD_ALIGNED)
        pose = d.oMf[f]
        return PeerTerms(p=pose.translation.copy(), R=pose.rotation.copy(), J=J.copy(),
                         Jdot_qd=np.concatenate((acc.linear, acc.angular)), M=M, C_qd=C_qd,
                         gravity=g, det_J=float(np.linalg.det(J)))


def check_against_mujoco(n: int = 20, seed: int = 0) -> float:
    """Largest difference of any term between Pinocchio and MuJoCo C at n random states."""
    pt, mt = PinocchioTerms(), numpy_peer.MujocoTerms()
    rng = np.random.default_rng(seed)
    worst = 0.0
    for _ in range(n):
        q, qd = rng.uniform(-2.5, 2.5, pt.nv), rng.uniform(-2.0, 2.0, pt.nv)
        a, b = pt(q, qd), mt(q, qd)
        for k in PeerTerms._fields:
            worst = max(worst, float(np.max(np.abs(np.asarray(getattr(a, k)) - np.asarray(getattr(b, k))))))
    return worst
