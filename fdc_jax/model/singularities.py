"""The singular postures of any serial arm, found from its model and grouped into kinds.

Our addition (the paper studies the Indy7's three known singularities). `singular_search` drives
seeded starts onto postures q* where sigma_min(J(q*)) = 0; this module groups them.

Kinds. At q* with rank deficiency r, let U0 (6, r) be the lost task directions (left singular
vectors of the zero singular values) and V0 (nv, nv - 6 + r) the right ones. The joint directions
that leave the singular set to first order span the rows of G[(a, b), k] = U0_a^T dJ/dq_k V0_b:
its normal space, one direction for a 6-DOF arm at r = 1, two for a 7-DOF arm. Postures are
grouped by r and by the overlap of their normal spaces (product of the cosines of the principal
angles >= `SAME_KIND`); the representative of a kind is its member whose normal space lies closest
to the joint axes (the purest), which the other members join. The note names the joints that leave
the singularity and the pairs of joint axes that are parallel (or collinear) at q* and stop being so
along the normal (the Indy7's wrist: joints 4 and 6). The lost direction u is reported (end-effector
and base frames) but does not group: it turns with the joints that take no part in the singularity
(q1 in the base frame, the wrist joints in the end-effector frame), where the normal space does not.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import numpy as np

from fdc_jax.model.chain import _forward_kinematics, site_pose
from fdc_jax.model.robot import Robot
from fdc_jax.model.singular_search import (CANONICAL, SINGULAR_TOL, _jacobians, _padded, descend, joint_ranges,
                                           model_ranges, seed_postures, sigma_min, sigma_min_and_gradient,
                                           singular_postures)

__all__ = ["SingularKind", "classify", "descend", "find_singularities", "group_postures", "joint_ranges",
           "model_ranges", "seed_postures", "sigma_min", "sigma_min_and_gradient", "singular_postures"]

RANK_TOL = 1e-6  # singular values below this count as lost (rank deficiency)
SAME_KIND = 0.9  # least overlap of normal spaces within a kind
SNAP = np.deg2rad(3.0)  # [rad] a representative's joints this near a canonical angle are tried there
ALIGN_TOL = 1e-6  # [rad, m] axes parallel (and lines collinear) below this
UNALIGN_STEP = 1e-3  # [rad] step along the normal that must break an alignment


class SingularKind(NamedTuple):
    """One kind of singular posture of an arm (NumPy float64; joints 0-based in fields, 1-based in note)."""

    name: str  # 'kind_0', 'kind_1', ... in decreasing count
    note: str  # e.g. "rank 5; leaves along joint 5; joints 4 and 6 parallel"
    q: np.ndarray  # (nv,) representative posture q* [rad]
    sigma_min: float  # smallest singular value of J at q* [J's units]
    rank_deficiency: int  # 6 - rank J(q*)
    lost: np.ndarray  # (6,) lost task direction (left singular vector), end-effector frame (linear, angular)
    lost_world: np.ndarray  # (6,) the same in the base (world) frame
    normal: np.ndarray  # (k, nv) orthonormal joint directions that leave the singular set at q*
    aligned: tuple[tuple[int, int], ...]  # joint pairs whose axes align at q* and part along the normal
    count: int  # starts that reached this kind
    members: np.ndarray  # (count, nv) the singular postures they reached [rad]


def _axes(robot: Robot, q: jax.Array):
    fr = _forward_kinematics(robot, q)
    return fr.axis, fr.anchor, site_pose(robot, q)[1]


_axes_jit = jax.jit(jax.vmap(_axes, in_axes=(None, 0)))


def _sign(x: np.ndarray) -> np.ndarray:
    return x if x[np.argmax(np.abs(x))] >= 0 else -x


class _Point(NamedTuple):
    q: np.ndarray
    sigma: float
    r: int
    U0: np.ndarray  # (6, r)
    normal: np.ndarray  # (k, nv)
    purity: float


def _analyse(J: np.ndarray, dJ: np.ndarray, q: np.ndarray) -> _Point:
    """Rank deficiency, lost directions and normal space at one singular posture."""
    nv = J.shape[1]
    U, S, Vt = np.linalg.svd(J)  # full: Vt (nv, nv), S (6,)
    r = max(1, int(np.sum(S < RANK_TOL)))
    U0, V0 = U[:, 6 - r:], Vt[6 - r:].T  # (6, r), (nv, nv - 6 + r)
    G = np.einsum("ia,ijk,jb->abk", U0, dJ, V0).reshape(-1, nv)
    _, sg, Wt = np.linalg.svd(G)
    k = max(1, int(np.sum(sg > 1e-6 * max(sg[0], 1e-300))))
    normal = Wt[:k]
    proj = np.sum(normal**2, axis=0)  # |P e_j|^2 per joint: 0/1 for a normal space along joint axes
    return _Point(q, float(S[-1]), r, U0, normal, float(np.sum(proj**2) / k))


def _overlap(a: np.ndarray, b: np.ndarray) -> float:
    """Product of the cosines of the principal angles between two normal spaces (0 if dims differ)."""
    if a.shape != b.shape:
        return 0.0
    return float(np.prod(np.linalg.svd(a @ b.T, compute_uv=False)))


def _aligned_pairs(robot: Robot, q: np.ndarray, normal: np.ndarray) -> tuple[tuple[int, int, bool], ...]:
    """Pairs (i, j, collinear) of joint axes parallel at q that part when q moves along the normal."""
    steps = np.concatenate([q[None], q[None] + UNALIGN_STEP * normal])
    A, O, _ = _padded(_axes_jit, robot, steps, rows=8)
    out = []
    for i in range(robot.nv):
        for j in range(i + 1, robot.nv):
            cross = np.linalg.norm(np.cross(A[:, i], A[:, j]), axis=-1)
            if cross[0] < ALIGN_TOL and np.max(cross[1:]) > 0.1 * UNALIGN_STEP:
                d = O[0, j] - O[0, i]
                out.append((i, j, bool(np.linalg.norm(d - (d @ A[0, i]) * A[0, i]) < ALIGN_TOL)))
    return tuple(out)


def _note(robot: Robot, p: _Point, pairs) -> str:
    lead = np.sum(p.normal**2, axis=0)
    joints = [str(j + 1) for j in np.flatnonzero(lead >= 0.25 * lead.max())]
    parts = [f"rank {6 - p.r}", f"leaves along joint{'s' if len(joints) > 1 else ''} {', '.join(joints)}"]
    parts += [f"joints {i + 1} and {j + 1} {'collinear' if c else 'parallel'}" for i, j, c in pairs]
    return "; ".join(parts)


def _leader_order(p: _Point):
    """Purest normal space first, then fewest joints at canonical angles (the least special posture of
    the kind), then the smallest |q|."""
    canonical = int(np.sum(np.min(np.abs(p.q[:, None] - CANONICAL[None]), axis=1) < 1e-9))
    return (-round(p.purity, 9), canonical, float(np.linalg.norm(p.q)))


def _polish(robot: Robot, leaders: list) -> list:
    """Each representative with its joints near canonical angles held there and the others descended
    again, where that stays singular and of the same kind (a clean q5 = 0 for a wrist, say)."""
    q0 = np.stack([p.q for p in leaders])
    gap = np.abs(q0[..., None] - CANONICAL)
    near = CANONICAL[np.argmin(gap, axis=-1)]
    held = np.min(gap, axis=-1) < SNAP
    moved = held & (np.min(gap, axis=-1) > 1e-12)
    held[held.all(axis=1)] = False
    q = descend(robot, np.where(held, near, q0), 1.0 - held)
    J, dJ = _jacobians(robot, q)
    out = []
    for i, p in enumerate(leaders):
        new = _analyse(J[i], dJ[i], q[i])
        same = ((moved[i] & held[i]).any() and new.sigma < SINGULAR_TOL and new.r == p.r
                and new.purity >= p.purity - 1e-9 and _overlap(new.normal, p.normal) >= SAME_KIND)
        out.append(new if same else p)
    return out


def group_postures(robot: Robot, q: np.ndarray) -> tuple[SingularKind, ...]:
    """Group singular postures into kinds (module docstring), largest first.

    Args:
      robot: the arm.
      q: (m, nv) singular postures [rad].

    Returns:
      The `SingularKind`s, named kind_0, kind_1, ... in decreasing count.
    """
    if len(q) == 0:
        return ()
    J, dJ = _jacobians(robot, q)
    points = sorted((_analyse(J[i], dJ[i], q[i]) for i in range(len(q))), key=_leader_order)
    leaders: list[_Point] = []
    members: list[list[np.ndarray]] = []
    for p in points:
        for k, lead in enumerate(leaders):
            if lead.r == p.r and _overlap(lead.normal, p.normal) >= SAME_KIND:
                members[k].append(p.q)
                break
        else:
            leaders.append(p)
            members.append([p.q])
    order = sorted(range(len(leaders)), key=lambda k: -len(members[k]))
    leaders = _polish(robot, leaders)
    kinds = []
    for rank, k in enumerate(order):
        p = leaders[k]
        R = _padded(_axes_jit, robot, p.q[None], rows=8)[2][0]
        u = _sign(p.U0[:, -1])
        pairs = _aligned_pairs(robot, p.q, p.normal)
        kinds.append(SingularKind(
            name=f"kind_{rank}", note=_note(robot, p, pairs), q=p.q, sigma_min=p.sigma,
            rank_deficiency=p.r, lost=np.concatenate([R.T @ u[:3], R.T @ u[3:]]), lost_world=u,
            normal=p.normal, aligned=tuple((i, j) for i, j, _ in pairs), count=len(members[k]),
            members=np.stack(members[k])))
    return tuple(kinds)


def find_singularities(robot: Robot, n_starts: int = 256, seed: int = 0) -> tuple[SingularKind, ...]:
    """The arm's kinds of singular posture, from `n_starts` seeded starts (module docstring).

    Deterministic in (robot, n_starts, seed). Float64 throughout.

    Args:
      robot: the arm (any serial hinge chain with nv >= 6).
      n_starts: number of starts (a few hundred cover a 6- or 7-DOF arm).
      seed: the seed of the starts.

    Returns:
      The `SingularKind`s, largest count first; empty if no start reached a singular posture.

    Raises:
      ValueError: for n_starts < 1 or an arm with fewer than 6 joints.
    """
    if int(n_starts) < 1:
        raise ValueError(f"find_singularities: n_starts must be >= 1, got {n_starts}")
    if robot.nv < 6:
        raise ValueError(f"find_singularities: the arm has {robot.nv} joints; a 6-D task needs at least 6")
    return group_postures(robot, singular_postures(robot, int(n_starts), int(seed)))


def classify(robot: Robot, kinds, q) -> int | None:
    """Index of the kind whose normal space the singular posture q shares, None if q is not singular
    (sigma_min >= `SINGULAR_TOL`) or matches none.

    Args:
      robot: the arm.
      kinds: the `SingularKind`s of `find_singularities`.
      q: (nv,) posture [rad].

    Returns:
      The index into `kinds`, or None.
    """
    q = np.asarray(q, dtype=np.float64)
    J, dJ = _jacobians(robot, q[None])
    p = _analyse(J[0], dJ[0], q)
    if p.sigma >= SINGULAR_TOL:
        return None
    scores = [(_overlap(k.normal, p.normal) if k.rank_deficiency == p.r else 0.0) for k in kinds]
    best = int(np.argmax(scores)) if scores else -1
    return best if best >= 0 and scores[best] >= SAME_KIND else None
