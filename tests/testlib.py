"""What several test modules share: the repository root, the study scripts, a small test trajectory,
one jitted runner for FDC over stacked paths."""

from __future__ import annotations

import functools
import importlib.util
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from fdc_jax.control.config import DT
from fdc_jax.control.fdc import fdc
from fdc_jax.control.targets import Trajectory
from fdc_jax.model.chain import site_pose
from fdc_jax.model.ik import HOME
from fdc_jax.model.robot import load_robot
from fdc_jax.sim.rollout import simulate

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


@functools.partial(jax.jit, static_argnames=("config",))
def simulate_paths(nominal, gains, trajs: Trajectory, config, limits):
    """FDC on the nominal plant over stacked equal-length trajectories: (Metrics, StepLog), batched.

    One module-level program per (config, shapes), with the robot, gains, paths and limits as
    arguments: every test that runs the same configuration on the same horizon shares it.
    """
    return jax.vmap(lambda tr: simulate(fdc(nominal, None, gains, config, limits), tr, limits))(trajs)


def png_pixels(png) -> np.ndarray:
    """(H, W, 3) uint8 RGB of a PNG given as a path or as bytes."""
    import io

    from PIL import Image
    src = io.BytesIO(png) if isinstance(png, (bytes, bytearray)) else png
    with Image.open(src) as im:
        return np.asarray(im.convert("RGB"))


def assert_drawn(png, min_colour_share: float = 2e-3, min_colours: int = 3) -> None:
    """The figure holds drawn data, not only its frame: coloured (non-grey) pixels cover at least
    `min_colour_share` of it, in at least `min_colours` distinct hues (30 deg bins), and it is
    neither blank nor filled (ink, the non-white pixels, between 1 % and 95 %)."""
    rgb = png_pixels(png).astype(float) / 255.0
    ink = np.mean(np.any(rgb < 0.94, axis=-1))
    assert 0.01 < ink < 0.95, f"ink share {ink:.3f}: blank or filled"
    chroma = rgb.max(axis=-1) - rgb.min(axis=-1)
    coloured = chroma > 0.25
    assert coloured.mean() >= min_colour_share, f"coloured share {coloured.mean():.2e}: no data drawn"
    r, g, b = (rgb[..., i][coloured] for i in range(3))
    hue = np.degrees(np.arctan2(np.sqrt(3.0) * (g - b), 2 * r - g - b)) % 360.0
    counts = np.bincount((hue // 30).astype(int), minlength=12)
    hues = int(np.sum(counts > 0.02 * coloured.sum()))
    assert hues >= min_colours, f"{hues} hues: the lines are not all drawn"


def mujoco_site_kinematics(robot, mj, md, q):
    """MuJoCo C's end-effector site at q: (position (3,), rotation (3, 3), Jp (3, nv), Jr (3, nv)).

    The independent reference of the Pinocchio and Drake chains' tests.
    """
    import mujoco
    md.qpos[:] = q
    mujoco.mj_kinematics(mj, md)
    mujoco.mj_comPos(mj, md)
    jp, jr = np.zeros((3, robot.nv)), np.zeros((3, robot.nv))
    mujoco.mj_jacSite(mj, md, jp, jr, robot.site_id)
    return md.site_xpos[robot.site_id].copy(), md.site_xmat[robot.site_id].reshape(3, 3).copy(), jp, jr


def sigma_min_and_tcp(m, q, site: str = "tcp"):
    """MuJoCo C at q on model `m`: the smallest singular value of the site's 6 x nv Jacobian, and the
    site's position (3,). The reference of the example arms' header checks."""
    import mujoco
    d = mujoco.MjData(m)
    d.qpos[:] = q
    mujoco.mj_forward(m, d)
    jp, jr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
    mujoco.mj_jacSite(m, d, jp, jr, mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, site))
    return np.linalg.svd(np.vstack([jp, jr]), compute_uv=False)[-1], d.site_xpos[0].copy()
