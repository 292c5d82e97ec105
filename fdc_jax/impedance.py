"""The task-space impedance of the nominal plant: pose error, explicit PD, stable PD, reshaping.

One function per equation of the paper (section III-B, III-C):

- `pose_error`: e and edot of eqs. (2), (10);
- `explicit_pd_acceleration`: the explicit-Euler PD of [12], eq. (22);
- `stable_pd_acceleration`: the implicit-Euler stable PD, eqs. (10)-(12);
- `joint_damping`: the selective joint damping b = b0 exp(-|J|^2 / a^2), eqs. (16)-(17);
- `saturate_spring_force`: the spring-force saturation of eq. (18), as printed and continuous/smooth.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from fdc_jax import so3
from fdc_jax.dynamics import RobotTerms, spd_solve
from fdc_jax.targets import TargetSample


def pose_error(target: TargetSample, terms: RobotTerms, qdot: jax.Array) -> tuple[jax.Array, jax.Array]:
    """e = (p_des - p, log(R_des R^T)) and edot = (v_des, w_des) - J qdot, world frame. Each (6,)."""
    e = jnp.concatenate([target.p - terms.p, so3.orientation_error(target.R, terms.R)])
    edot = jnp.concatenate([target.v, target.w]) - terms.J @ qdot
    return e, edot


def joint_damping(det_J: jax.Array, b0: jax.Array, a: jax.Array) -> jax.Array:
    """Selective joint damping, eq. (17): b = b0 exp(-|J|^2 / a^2) [N m s/rad].

    A bump of height b0 and width a (in det J, [m^3]) centred on the singularity |J| = 0.
    Smooth in det J, b0 and a everywhere.
    """
    return b0 * jnp.exp(-(det_J / a) ** 2)


def saturate_spring_force(Ke: jax.Array, e: jax.Array, f_cut: jax.Array, kind: str = "continuous",
                          sharpness: float = 8.0) -> tuple[jax.Array, jax.Array]:
    """Spring-force saturation, eq. (18). Returns (f_spring (6,), s ()) with s the scale on K.

    ||Ke|| is the norm of the whole 6-vector (force [N] and moment [N m] together), as printed: the
    paper gives a single scalar f_cut [N]. With K of eq. (23), 1 mm of position error weighs as much
    as 1.7 deg of orientation error.

    kind:
      - "none": f = Ke, s = 1.
      - "paper": eq. (18) as printed, f = Ke if ||Ke|| < f_cut else f_cut e / ||e||, s = 1 (the
        implicit -dt K pdot of eq. (10) stays unsaturated). With anisotropic K the force jumps in
        magnitude and direction at the switch (Ke is not parallel to e). Gradient: zero with respect
        to f_cut below the switch and with respect to K above it; undefined at the switch.
      - "continuous": s = min(1, f_cut / ||Ke||), f = s K e, and the caller scales K by s in the
        implicit term too, so the whole spring is K_eff = s K: continuous in e at the switch, the
        force never exceeds f_cut. Gradient: zero w.r.t. f_cut below the switch, zero w.r.t. |K|
        (not its direction) above it.
      - "smooth": s = (1 + (||Ke|| / f_cut)^n)^(-1/n) with n = `sharpness`: a smooth minimum of 1
        and f_cut/||Ke||, for gradient tuning; its gradient is non-zero everywhere; ||f|| < f_cut.
    """
    n = so3.safe_norm(Ke)
    if kind == "none":
        return Ke, jnp.ones_like(n)
    if kind == "paper":
        dir_e = e / jnp.where(n > 0, so3.safe_norm(e), 1.0)
        return jnp.where(n < f_cut, Ke, f_cut * dir_e), jnp.ones_like(n)
    if kind == "continuous":
        s = jnp.minimum(1.0, f_cut / jnp.where(n > 0, n, 1.0))
        s = jnp.where(n > f_cut, s, 1.0)
        return s * Ke, s
    if kind == "smooth":
        r = n / f_cut
        s = jnp.exp(-jnp.log1p(r**sharpness) / sharpness)
        return s * Ke, s
    raise ValueError(f"unknown saturation '{kind}'")


def explicit_pd_acceleration(terms: RobotTerms, qdot: jax.Array, f_spring: jax.Array,
                             D: jax.Array, edot: jax.Array, b: jax.Array) -> tuple[jax.Array, jax.Array]:
    """Explicit-Euler PD, eq. (22) with eq. (16): qddot = M^-1 (J^T f_ee - C qdot - b qdot).

    f_ee = f_spring + D edot is evaluated at the current state; gravity is compensated exactly by
    the nominal model. Returns (qddot (nv,), f_ee (6,)).
    """
    f = f_spring + D * edot
    rhs = terms.J.T @ f - terms.coriolis - b * qdot
    return spd_solve(terms.M, rhs), f


def stable_pd_acceleration(terms: RobotTerms, qdot: jax.Array, f_spring: jax.Array, K_eff: jax.Array,
                           D: jax.Array, edot: jax.Array, b: jax.Array,
                           dt: float) -> tuple[jax.Array, jax.Array]:
    """Stable PD, eqs. (10)-(12), with the joint damping of eq. (16) taken implicitly.

    .. math::
        \\bar M \\ddot q = J^T (f_s - \\Delta t K \\dot p + D(\\dot e - \\Delta t \\dot J \\dot q))
                          - C \\dot q - b \\dot q,
        \\quad \\bar M = M + \\Delta t J^T D J + \\Delta t\\, b I

    with pdot = J qdot and f_s the (possibly saturated) spring force K e. The damping torque of
    eq. (16) is evaluated at the next velocity, -b (qdot + dt qddot), like the task damping of eq.
    (10): taken explicitly it would be stable only for dt b < 2 M_ii, and the Indy7's last joint
    (M_66 ~ 6e-4 kg m^2) would cap b at ~2 N m s/rad, far below b0 = 50. Returns (qddot, f_ie)
    with f_ie the implicit force of eq. (10) at the solved acceleration.
    """
    J = terms.J
    pdot = J @ qdot
    Mbar = terms.M + dt * (J.T * D) @ J + dt * b * jnp.eye(J.shape[1], dtype=J.dtype)
    rhs = J.T @ (f_spring - dt * K_eff * pdot + D * (edot - dt * terms.Jdot_qdot)) - terms.coriolis - b * qdot
    qdd = spd_solve(Mbar, rhs)
    f_ie = f_spring - dt * K_eff * pdot + D * (edot - dt * (J @ qdd + terms.Jdot_qdot))
    return qdd, f_ie
