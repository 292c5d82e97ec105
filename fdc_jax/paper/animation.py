"""An animation of a rollout: the arm's links in 3D beside det J (or w) and the joint-rate ratios.

`animate_rollout` draws, for every frame, the links as segments between the body origins (forward
kinematics of every body at the logged joint angles), the target path, the end-effector trace so
far, and beside it the singularity measure of eq. (17) and the peak |qdot_i| / qdot_max_i and
|qddot_i| / qddot_max_i over the joints against the limit 1 (eq. 3). It draws on an Agg canvas (no display):
the still parts once, then each frame only the moving artists over them (blitting); a .gif is written
through Pillow, an .mp4 through ffmpeg if installed.
"""

from __future__ import annotations

import os
from pathlib import Path

import jax
import numpy as np
from matplotlib import animation
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from fdc_jax.control.limits import Limits
from fdc_jax.control.targets import Trajectory
from fdc_jax.model.chain import body_positions, site_pose
from fdc_jax.model.robot import Robot

FRAMES = 120  # frames drawn at most (the log is subsampled evenly)
FPS = 20
DPI = 80  # [dots per inch] of the frames (10 x 5 in: 800 x 400 pixels)
FORMATS = (".gif", ".mp4")


def check_animation_path(path) -> None:
    """Check, before any work, that this machine can write the animation file.

    Args:
      path: a .gif or .mp4 file.

    Raises:
      ValueError: (one line) for another suffix, or .mp4 without ffmpeg.
    """
    suffix = Path(path).suffix.lower()
    if suffix not in FORMATS:
        raise ValueError(f"--animate {path}: expected a .gif or .mp4 file")
    if suffix == ".mp4" and not animation.writers.is_available("ffmpeg"):
        raise ValueError(f"--animate {path}: .mp4 needs ffmpeg, which is not installed; write a .gif")


_fk = jax.jit(jax.vmap(lambda r, q: (body_positions(r, q), site_pose(r, q)[0]), in_axes=(None, 0)))


def animate_rollout(robot: Robot, traj: Trajectory, log, limits: Limits, path, title: str = "",
                    frames: int = FRAMES) -> str:
    """Write the animation of a rollout (`log` from `simulate`, every step or decimated) to `path`.

    Args:
      robot: the arm drawn.
      traj: the `Trajectory` followed.
      log: the rollout's `StepLog`.
      limits: the `Limits` shown.
      path: .gif or .mp4 file.
      title: figure title.
      frames: most frames drawn.

    Returns:
      The path written.

    Raises:
      ValueError: as `check_animation_path`.
    """
    check_animation_path(path)
    q = np.asarray(log.q, np.float64)
    n = len(q)
    t_log = np.linspace(float(traj.t[0]), float(traj.t[-1]), n)
    idx = np.unique(np.linspace(0, n - 1, min(frames, n)).round().astype(int))
    bodies = np.asarray(_fk(robot, q[idx])[0])
    _, ee_all = (np.asarray(x) for x in _fk(robot, q[:: max(1, n // 600)]))
    ee_t = np.linspace(t_log[0], t_log[-1], len(ee_all))
    measure = np.asarray(log.det_J, np.float64)
    r_qd = np.max(np.abs(np.asarray(log.qd)) / np.asarray(limits.qd_max), axis=1)
    r_qdd = np.max(np.abs(np.asarray(log.qdd)) / np.asarray(limits.qdd_max), axis=1)
    target = np.asarray(traj.p, np.float64)
    parent = robot.body_parent

    fig = Figure(figsize=(10.0, 5.0), dpi=DPI)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    ax_m, ax_r = fig.add_subplot(2, 2, 2), fig.add_subplot(2, 2, 4)
    pts = np.concatenate([bodies.reshape(-1, 3), target])
    lo, hi = pts.min(0), pts.max(0)
    c, half = (lo + hi) / 2, max(float(np.max(hi - lo)) / 2, 0.1)
    ax.set(xlim=(c[0] - half, c[0] + half), ylim=(c[1] - half, c[1] + half), zlim=(c[2] - half, c[2] + half),
           xlabel="x [m]", ylabel="y [m]", zlabel="z [m]", title=f"{robot.name}: {title}" if title else robot.name)
    ax.plot(*target.T, color="tab:green", lw=1.0, label="target path")
    trace, = ax.plot([], [], [], color="tab:red", lw=1.2, label="end effector")
    links = [ax.plot([], [], [], color="0.25", lw=3, marker="o", ms=3)[0] for b in range(1, len(parent))]
    ax.legend(loc="upper left", fontsize=7)
    label = "det J" if robot.nv == 6 else "w = sqrt(det J J^T)"
    ax_m.plot(t_log, measure, color="k")
    ax_m.axhline(0.0, color="0.6", lw=0.8)
    ax_m.set_ylabel(label)
    ax_r.plot(t_log, r_qd, label="max |qd_i| / qd_max_i")
    ax_r.plot(t_log, r_qdd, label="max |qdd_i| / qdd_max_i")
    ax_r.axhline(1.0, color="tab:red", lw=0.8, ls="--")
    ax_r.set(xlabel="t [s]", ylabel="ratio to limit", yscale="log",
             ylim=(1e-3, max(2.0, 1.5 * float(max(r_qd.max(), r_qdd.max())))))
    ax_r.legend(fontsize=7)
    cursors = [a.axvline(t_log[0], color="tab:orange", lw=1) for a in (ax_m, ax_r)]

    def draw(k):
        xyz = bodies[k]
        for line, b in zip(links, range(1, len(parent))):
            seg = xyz[[parent[b], b]]
            line.set_data(seg[:, 0], seg[:, 1])
            line.set_3d_properties(seg[:, 2])
        upto = ee_all[ee_t <= t_log[idx[k]] + 1e-12]
        trace.set_data(upto[:, 0], upto[:, 1])
        trace.set_3d_properties(upto[:, 2])
        for cur in cursors:
            cur.set_xdata([t_log[idx[k]]] * 2)
        return [*links, trace, *cursors]

    fig.tight_layout()
    dynamic = [*links, trace, *cursors]
    frames_rgba = _blitted_frames(fig, dynamic, draw, len(idx))
    if Path(path).suffix.lower() == ".gif":
        _write_gif(path, frames_rgba)
    else:
        _write_mp4(path, frames_rgba)
    return os.fspath(path)


def _blitted_frames(fig: Figure, dynamic: list, update, n: int):
    """RGBA arrays of the n frames: the figure without `dynamic` drawn once, then per frame that
    background restored and only the `dynamic` artists (after `update(k)`) drawn over it."""
    for a in dynamic:
        a.set_animated(True)  # left out of the background
    canvas = fig.canvas
    canvas.draw()
    background = canvas.copy_from_bbox(fig.bbox)
    for k in range(n):
        canvas.restore_region(background)
        update(k)
        for a in dynamic:
            a.axes.draw_artist(a)
        yield np.asarray(canvas.buffer_rgba()).copy()


def _write_gif(path, frames) -> None:
    from PIL import Image
    images = [Image.fromarray(f[..., :3]).convert("P", palette=Image.Palette.ADAPTIVE) for f in frames]
    images[0].save(os.fspath(path), save_all=True, append_images=images[1:], duration=round(1000 / FPS), loop=0)


def _write_mp4(path, frames) -> None:
    """Raw RGBA frames piped to ffmpeg (H.264, yuv420p: what players read)."""
    import subprocess
    import matplotlib
    proc = None
    for f in frames:
        if proc is None:
            h, w = f.shape[:2]
            cmd = [matplotlib.rcParams["animation.ffmpeg_path"], "-y", "-loglevel", "error", "-f", "rawvideo",
                   "-pix_fmt", "rgba", "-s", f"{w}x{h}", "-r", str(FPS), "-i", "-",
                   "-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2", "-vcodec", "libx264", "-pix_fmt", "yuv420p", os.fspath(path)]
            proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stderr=subprocess.PIPE)
        proc.stdin.write(f.tobytes())
    _, err = proc.communicate()
    if proc.returncode != 0:
        raise ValueError(f"--animate {path}: ffmpeg failed: {err.decode(errors='replace').strip()[-300:]}")
