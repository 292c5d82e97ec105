"""Energy-based impedance reshaping, section III-C: selective joint damping and spring-force saturation.

- `joint_damping`: the selective joint damping b = b0 exp(-|J|^2 / a^2), eqs. (16)-(17);
- `saturate_spring_force`: the spring-force saturation of eq. (18), as printed and continuous/smooth;
- `f_cut_schedule`: a selective f_cut(|J|) in the spirit of eq. (17), high far from singularities.
The constraint-aware saturation is in `fdc_jax.control.constraint`.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from fdc_jax.control.config import Saturation
from fdc_jax.model import so3


def joint_damping(det_J: jax.Array, b0: jax.Array, a: jax.Array) -> jax.Array:
    """Selective joint damping, eq. (17): b = b0 exp(-|J|^2 / a^2) [N m s/rad].

    A bump of height b0 and width a (in det J, [m^3]) centred on the singularity |J| = 0.
    Smooth in det J, b0 and a everywhere.
    """
    return b0 * jnp.exp(-(det_J / a) ** 2)


def f_cut_schedule(det_J: jax.Array, f_cut: jax.Array, a: jax.Array, near: float) -> jax.Array:
    """Selective spring-force cap [N], the bump of eq. (17) turned upside down:

    .. math:: f_{cut}(|J|) = f_{cut} (1 - (1 - \\rho) \\exp(-|J|^2 / a^2))

    f_cut far from singularities, rho f_cut (`near`, static) at |J| = 0, over the width a of the
    joint damping's bump. Smooth in det J, f_cut and a.
    """
    return f_cut * (1.0 - (1.0 - near) * jnp.exp(-(det_J / a) ** 2))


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
    if kind == Saturation.NONE:
        return Ke, jnp.ones_like(n)
    if kind == Saturation.PAPER:
        dir_e = e / jnp.where(n > 0, so3.safe_norm(e), 1.0)
        return jnp.where(n < f_cut, Ke, f_cut * dir_e), jnp.ones_like(n)
    if kind == Saturation.CONTINUOUS:
        s = jnp.minimum(1.0, f_cut / jnp.where(n > 0, n, 1.0))
        s = jnp.where(n > f_cut, s, 1.0)
        return s * Ke, s
    if kind == Saturation.SMOOTH:
        r = n / f_cut
        s = jnp.exp(-jnp.log1p(r**sharpness) / sharpness)
        return s * Ke, s
    raise ValueError(f"unknown saturation '{kind}'")


def applied_spring_scale(Ke: jax.Array, f_spring: jax.Array, s: jax.Array, kind: str) -> jax.Array:
    """The factor ||f_spring|| / ||K e|| by which the saturation reduced the spring force (1 if none).

    Equal to the K scale `s` for "none", "continuous" and "smooth"; for "paper" (whose K scale is 1)
    it is f_cut / ||K e|| once saturated. This is what step logs report as `sat`.
    """
    if kind != Saturation.PAPER:
        return s
    n = so3.safe_norm(Ke)
    return jnp.where(n > 0, so3.safe_norm(f_spring) / jnp.where(n > 0, n, 1.0), 1.0)
