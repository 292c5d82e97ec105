"""The nominal plant P_n of the forward-dynamics simulation, eq. (5)."""

from __future__ import annotations

import jax


def nominal_plant_step(q: jax.Array, qdot: jax.Array, qddot: jax.Array,
                       dt: float) -> tuple[jax.Array, jax.Array]:
    """Eq. (5), explicit Euler: q_{t+1} = q_t + dt qdot_t, qdot_{t+1} = qdot_t + dt qddot_t."""
    return q + dt * qdot, qdot + dt * qddot
