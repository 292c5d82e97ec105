"""What several test modules share: the repository root, the study scripts, a small test trajectory."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from fdc_jax.control.config import DT
from fdc_jax.control.targets import Trajectory
from fdc_jax.model.chain import site_pose
from fdc_jax.model.ik import HOME
from fdc_jax.model.robot import load_robot

REPO = Path(__file__).resolve().parents[1]
_T = 200  # steps (0.1 s) per test trajectory


def load_study(name: str):
    """The script studies/<name>.py as a module (the study scripts are not a package)."""
    spec = importlib.util.spec_from_file_location(f"{name}_study", REPO / "studies" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def wrist_line(T: int = _T, q5_end_deg: float = -80.0, dt: float = DT) -> Trajectory:
    """From home toward the wrist singularity (q5 -> 0): the FK of a minimum-jerk joint line (NumPy)."""
    robot = load_robot()
    end = HOME.copy()
    end[4] = np.deg2rad(q5_end_deg)
    t = dt * np.arange(T)
    s = t / t[-1]
    s = 10 * s**3 - 15 * s**4 + 6 * s**5
    qs = HOME + s[:, None] * (end - HOME)
    with jax.enable_x64(True):
        p, R = jax.vmap(lambda q: site_pose(robot, jnp.asarray(q)))(qs)
    p, R = np.asarray(p, np.float64), np.asarray(R, np.float64)
    v = np.gradient(p, dt, axis=0)
    W = np.einsum("tij,tkj->tik", np.gradient(R, dt, axis=0), R)
    w = np.stack([W[:, 2, 1], W[:, 0, 2], W[:, 1, 0]], axis=1)
    return Trajectory(t, p, R, v, w, np.gradient(v, dt, axis=0), np.gradient(w, dt, axis=0), HOME)
