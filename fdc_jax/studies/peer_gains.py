"""The QP peers' gains as they are compared with FDC: FDC's limits, and on a real plant FDC's NRIC.

A joint-reference peer on the real plant is followed by the same NRIC loop of eq. (6) that makes
the real plant follow FDC's nominal robot (`fdc_jax.control.nric.follow_reference`). For the two
to be compared on their references alone, the peer's loop gets the NRIC gains (Ka, Kp, Ki) FDC
uses on that arm and those limits: those of `recommendation` (eq. (25) on the Indy7; on any
other arm OUR rule's, Ka sized to the joint inertia, `fdc_jax.control.sizing`). eq. (25)'s
Ka = 600 N m s/rad on the last two joints is unstable in discrete time on a light wrist
(Ka dt / M_ii >= 2, `fdc_jax.model.real_plant`), so the fixed `nric_defaults` would judge the
loop, not the peer.
"""

from __future__ import annotations

import numpy as np

from fdc_jax.control.baselines.qp_ik import QPGains, make_qp_gains
from fdc_jax.control.limits import Limits
from fdc_jax.model.robot import Robot


def fdc_nric_gains(limits: Limits, robot: Robot) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(Ka, Kp, Ki), each (nv,), of eq. (6) that FDC's recommendation follows its nominal plant with.

    Args:
      limits: the judged `Limits`.
      robot: the nominal arm.

    Returns:
      (Ka [N m s/rad], Kp [1/s], Ki [1/s^2]).
    """
    from fdc_jax.studies.recommended import recommendation
    g = recommendation(limits, robot=robot).gains
    nv = robot.nv
    return tuple(np.broadcast_to(np.asarray(x, dtype=float), (nv,)).copy() for x in (g.Ka, g.Kp, g.Ki))


def qp_peer_gains(limits: Limits, robot: Robot, real: bool = False, **overrides) -> QPGains:
    """`make_qp_gains(limits, robot)`, with FDC's NRIC gains (`fdc_nric_gains`) where `real`.

    Args:
      limits: the judged `Limits`.
      robot: the nominal arm.
      real: the peer drives a real plant through NRIC.
      **overrides: other `make_qp_gains` arguments.

    Returns:
      The `QPGains`.

    Raises:
      ValueError: as `make_qp_gains` and `recommendation`.
    """
    nric = fdc_nric_gains(limits, robot) if real else None
    return make_qp_gains(limits, robot, nric=nric, **overrides)
