"""A published arm model (e.g. a MuJoCo Menagerie MJCF as its makers ship it) made fit for FDC and MJX.

FDC reads a model's kinematic tree, inertials and joint friction; nothing of MuJoCo's contact
model, integrator, solver, actuators, tendons, equality constraints or sensors. Published models
carry all of these, and some of them `mjx.put_model` refuses (an implicit integrator, cylinder-box
collision pairs, a PGS solver, ...). `compile_arm` compiles a model as written and, where MJX or
the serial-chain requirement of fdc_jax cannot take it, edits the `mujoco.MjSpec` before compiling
again, so that a model MuJoCo loads also loads here:

- missing asset files (meshes, textures, height fields; as a published MJCF without its
  ``assets/`` folder): the geoms using them (mesh geoms, and primitive geoms fitted to a mesh)
  and the assets are dropped. Bodies with an explicit ``<inertial>`` keep it; a moving body whose
  inertia MuJoCo infers from its geoms (``inertiafromgeom``) and which lost a mesh geom is named
  in the note: its inertia then comes from what is left;
- joints that hang off the end of the chain below the end effector's last joint and not on the
  path to the end effector (a gripper's fingers): locked where they are at qpos0 (the joints are
  removed, the finger bodies weld to the hand, their mass stays), with the tendons, equality
  constraints and actuators that use them; likewise the joints of bodies in another tree of the
  world than the arm's (a scene's free objects, a second arm), welded where they are at qpos0;
- whatever MJX refuses and FDC does not use (`mjx_fit`): collisions switched off (contype,
  conaffinity 0; contact pairs and excludes removed), the integrator set to Euler, the solver to
  Newton, fluid forces, bodies' gravity compensation (a passive force: FDC's torque carries g(q),
  eq. (9)) and unsupported enable flags off, sensors, tendons, equality constraints and actuators
  removed. The actuators' torque limits are first copied to their joints'
  ``actfrcrange`` (`fdc_jax.model.arm_limits` reads them back), keyframes lose their ``ctrl``.

Each edit is listed, and `ArmModel.notes` says in one line what was dropped (the CLI prints it).
A model that needs none of this compiles exactly as `mujoco.MjModel.from_xml_path` would load it.
Anything else that is not a serial hinge chain is refused with one line that names the joints.
"""

from __future__ import annotations

import os
from typing import NamedTuple

import mujoco
import numpy as np

from fdc_jax.model._mjx import mjx
from fdc_jax.model.arm_limits import actuator_torque_limits

_JOINT_TYPE = {mujoco.mjtJoint.mjJNT_FREE: "free", mujoco.mjtJoint.mjJNT_BALL: "ball",
               mujoco.mjtJoint.mjJNT_SLIDE: "slide", mujoco.mjtJoint.mjJNT_HINGE: "hinge"}
_MJX_ENABLE = 0
for _bit in getattr(mjx, "EnableBit", ()):
    _MJX_ENABLE |= int(_bit)


class ArmModel(NamedTuple):
    """A compiled arm model and what was changed to make it fit (empty for a model taken as written)."""

    model: mujoco.MjModel
    notes: tuple[str, ...]  # one short phrase per kind of edit


def _name(m: mujoco.MjModel, obj, i: int) -> str:
    return mujoco.mj_id2name(m, obj, i) or f"#{i}"


def _resolve(spec: mujoco.MjSpec, folder: str, file: str) -> str:
    if os.path.isabs(file):
        return file
    return os.path.join(spec.modelfiledir or "", folder or "", file)


def drop_missing_assets(spec: mujoco.MjSpec) -> list[str]:
    """Remove assets whose files are missing, and the geoms that use them; return the notes.

    A body without an explicit ``<inertial>`` whose inertia MuJoCo would infer from a dropped mesh
    geom (``inertiafromgeom`` "true", or "auto" without ``<inertial>``) is named in the note.
    """
    notes = []
    meshes = {m.name for m in spec.meshes if m.file and _missing(spec, spec.meshdir, m.file)}
    hfields = {h.name for h in spec.hfields if h.file and _missing(spec, spec.meshdir, h.file)}
    textures = [t for t in spec.textures if t.file and _missing(spec, spec.texturedir, t.file)]
    if not (meshes or hfields or textures):
        return notes
    from_geoms = spec.compiler.inertiafromgeom
    lost_inertia = set()
    n_geoms = 0
    for g in list(spec.geoms):
        # a primitive geom naming a mesh (a capsule or box fitted to it) needs the file as much as a mesh geom
        if g.meshname in meshes or (g.type == mujoco.mjtGeom.mjGEOM_HFIELD and g.hfieldname in hfields):
            body = g.parent
            if _moves(body) and (from_geoms == mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_TRUE or
                                 (from_geoms == mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_AUTO and
                                  not body.explicitinertial)):
                lost_inertia.add(body.name)
            spec.delete(g)
            n_geoms += 1
    for asset in [m for m in spec.meshes if m.name in meshes] + [h for h in spec.hfields if h.name in hfields]:
        spec.delete(asset)
    names = {t.name for t in textures}
    for t in textures:
        spec.delete(t)
    for mat in spec.materials:
        mat.textures = ["" if x in names else x for x in mat.textures]
    notes.append(f"{len(meshes) + len(hfields) + len(textures)} assets with missing files and their "
                 f"{n_geoms} geoms")
    if lost_inertia:
        notes.append(f"warning: bodies {sorted(lost_inertia)} took their inertia from dropped mesh geoms "
                     f"(no <inertial>): it now comes from their other geoms")
    return notes


def _moves(body) -> bool:
    """Whether a joint moves `body` (a joint on it or on an ancestor): a body welded to the world adds
    nothing to the arm's dynamics, so its inertia is no concern."""
    while body is not None and body.name != "world":
        if len(body.joints):
            return True
        body = body.parent
    return False


def _missing(spec, folder, file) -> bool:
    return not os.path.isfile(_resolve(spec, folder, file)) and file not in (spec.assets or {})


def chain_joints(m: mujoco.MjModel, site_body: int) -> tuple[list[int], list[int], list[int]]:
    """Joints on the path from the world to `site_body`, tool joints, and other joints (ids).

    Tool joints hang off the path below the path's last joint (a gripper's fingers: not on the
    way to the end effector, carried by the hand); other joints are off the path elsewhere.
    """
    path = []
    b = site_body
    while b != 0:
        path.append(b)
        b = int(m.body_parentid[b])
    path = path[::-1]  # world's child first
    on = set(path)
    chain = [j for j in range(m.njnt) if int(m.jnt_bodyid[j]) in on]
    chain.sort(key=lambda j: path.index(int(m.jnt_bodyid[j])))
    last = path.index(int(m.jnt_bodyid[chain[-1]])) if chain else len(path)
    below = set(path[last:])
    tool, other = [], []
    for j in range(m.njnt):
        if j in chain:
            continue
        b = int(m.jnt_bodyid[j])
        while b not in on and b != 0:
            b = int(m.body_parentid[b])
        (tool if b in below else other).append(j)
    return chain, tool, other


def _apart(m: mujoco.MjModel, joints: list[int], site_body: int) -> list[int]:
    """The `joints` in another tree of the world than the arm's (a scene's free objects, a second arm):
    nothing attaches them to the arm, so with contacts off they add nothing to its dynamics."""
    def root(b: int) -> int:
        while int(m.body_parentid[b]) != 0:
            b = int(m.body_parentid[b])
        return b
    arm = root(site_body)
    return [j for j in joints if root(int(m.jnt_bodyid[j])) != arm]


def _remove_joints(spec: mujoco.MjSpec, m: mujoco.MjModel, joints: list[int]) -> None:
    """Delete `joints` (ids of `m`) from `spec` with what refers to them; keyframes keep the rest."""
    names = {_name(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in joints}
    # an unnamed joint (a scene object's <freejoint/>) is found by its body's name
    on_bodies = {mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, int(m.jnt_bodyid[j])) or "" for j in joints
                 if not mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j)}
    keep_q = np.concatenate([np.arange(m.jnt_qposadr[j], m.jnt_qposadr[j] + _nq(m, j))
                             for j in range(m.njnt) if j not in joints] or [np.zeros(0, int)]).astype(int)
    keep_v = np.concatenate([np.arange(m.jnt_dofadr[j], m.jnt_dofadr[j] + _nv(m, j))
                             for j in range(m.njnt) if j not in joints] or [np.zeros(0, int)]).astype(int)
    for key, k in zip(spec.keys, range(m.nkey)):
        key.qpos = np.asarray(m.key_qpos[k])[keep_q]
        key.qvel = np.asarray(m.key_qvel[k])[keep_v]
    for j in list(spec.joints):
        if j.name in names or (not j.name and j.parent.name in on_bodies):
            spec.delete(j)


def _nq(m, j):
    return {0: 7, 1: 4}.get(int(m.jnt_type[j]), 1)


def _nv(m, j):
    return {0: 6, 1: 3}.get(int(m.jnt_type[j]), 1)


def mjx_fit(spec: mujoco.MjSpec, m: mujoco.MjModel) -> list[str]:
    """Drop or neutralise in `spec` what MJX may refuse and FDC never uses; return the notes.

    `m` is `spec` compiled as it stands: the actuators' torque limits on each joint
    (`fdc_jax.model.arm_limits.actuator_torque_limits`) are read from it and written to the
    joints' ``actfrcrange`` before the actuators go.
    """
    notes = []
    n_col = 0
    for g in spec.geoms:
        if g.contype or g.conaffinity:
            g.contype, g.conaffinity = 0, 0
            n_col += 1
    pairs, excludes = list(spec.pairs), list(spec.excludes)
    for x in pairs + excludes:
        spec.delete(x)
    if n_col or pairs or excludes:
        notes.append(f"collisions ({n_col} colliding geoms, {len(pairs)} contact pairs, {len(excludes)} excludes)")
    opt = spec.option
    if opt.integrator != mujoco.mjtIntegrator.mjINT_EULER:
        notes.append(f"integrator {mujoco.mjtIntegrator(opt.integrator).name[6:].lower()} -> Euler")
        opt.integrator = mujoco.mjtIntegrator.mjINT_EULER
    if opt.solver not in (mujoco.mjtSolver.mjSOL_NEWTON, mujoco.mjtSolver.mjSOL_CG):
        notes.append(f"solver {mujoco.mjtSolver(opt.solver).name[6:]} -> Newton")
        opt.solver = mujoco.mjtSolver.mjSOL_NEWTON
    if opt.density or opt.viscosity or np.any(opt.wind):
        notes.append("fluid forces")
        opt.density, opt.viscosity, opt.wind = 0.0, 0.0, np.zeros(3)
    compensated = [b for b in spec.bodies if b.gravcomp]
    for b in compensated:  # a passive force MuJoCo adds (qfrc_passive), which no term FDC reads includes
        b.gravcomp = 0.0
    if compensated:
        notes.append(f"gravity compensation of {len(compensated)} bodies (FDC's torque, eq. (9), carries gravity "
                     f"itself)")
    if opt.enableflags & ~_MJX_ENABLE:
        notes.append("enable flags")
        opt.enableflags = opt.enableflags & _MJX_ENABLE
    for what, items in (("sensors", spec.sensors), ("equality constraints", spec.equalities)):
        items = list(items)
        for x in items:
            spec.delete(x)
        if items:
            notes.append(f"{len(items)} {what}")
    actuators = list(spec.actuators)
    if actuators:
        tau = actuator_torque_limits(m)
        for j in range(m.njnt):
            if np.isfinite(tau[j]) and not m.jnt_actfrclimited[j]:
                joint = spec.joint(_name(m, mujoco.mjtObj.mjOBJ_JOINT, j))
                joint.actfrclimited = mujoco.mjtLimited.mjLIMITED_TRUE
                joint.actfrcrange = [-tau[j], tau[j]]
        for a in actuators:
            spec.delete(a)
        for key in spec.keys:
            key.ctrl, key.act = np.zeros(0), np.zeros(0)
        notes.append(f"{len(actuators)} actuators (their torque limits kept on the joints)")
    tendons = list(spec.tendons)
    for t in tendons:
        spec.delete(t)
    if tendons:
        notes.append(f"{len(tendons)} tendons")
    return notes


def site_or_error(m: mujoco.MjModel, site: str, where: str) -> int:
    sid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, site)
    if sid < 0:
        sites = [_name(m, mujoco.mjtObj.mjOBJ_SITE, i) for i in range(m.nsite)]
        bodies = [_name(m, mujoco.mjtObj.mjOBJ_BODY, i) for i in range(1, m.nbody)]
        raise ValueError(f"{where}: no end-effector site or body named '{site}'; its sites: {sites or 'none'}, "
                         f"its bodies: {bodies}")
    return sid


def check_chain(m: mujoco.MjModel, chain: list[int], other: list[int], site: str, where: str) -> None:
    jname = lambda j: _name(m, mujoco.mjtObj.mjOBJ_JOINT, j)  # noqa: E731
    if other:
        raise ValueError(f"{where}: joints {[jname(j) for j in other]} are not on the chain from the world to "
                         f"'{site}' (a second branch); fdc_jax needs a serial chain")
    if not chain:
        raise ValueError(f"{where}: no joint moves '{site}'")
    bad = [f"{jname(j)} ({_JOINT_TYPE.get(mujoco.mjtJoint(int(m.jnt_type[j])), '?')})" for j in chain
           if int(m.jnt_type[j]) != int(mujoco.mjtJoint.mjJNT_HINGE)]
    if bad:
        raise ValueError(f"{where}: joints {bad} are not hinges; fdc_jax needs a chain of hinge joints")
    bodies = [int(m.jnt_bodyid[j]) for j in chain]
    shared = sorted({jname(j) for j in chain if bodies.count(int(m.jnt_bodyid[j])) > 1})
    if shared:
        raise ValueError(f"{where}: joints {shared} move one body together; fdc_jax needs one hinge per link")


def compile_arm(spec: mujoco.MjSpec, site: str, where: str, lock_tool_joints: bool = True) -> ArmModel:
    """Compile `spec` as a serial hinge chain to `site` that MJX takes (module docstring).

    Args:
      spec: the model (edited in place); it must have the site `site`.
      site: the end-effector site.
      where: names the model in messages ("model path/to/arm.xml").
      lock_tool_joints: lock the joints of a tool hanging below the chain (a gripper's fingers);
        False: refuse them, naming them.

    Returns:
      `ArmModel` (model, notes).

    Raises:
      ValueError: (one line) naming the missing site (with the model's sites and bodies) or the
        joints that keep the model from being a serial hinge chain; or MuJoCo's or MJX's message.
    """
    notes = drop_missing_assets(spec)
    m = spec.compile()
    sid = site_or_error(m, site, where)
    chain, tool, other = chain_joints(m, int(m.site_bodyid[sid]))
    if tool and not lock_tool_joints:
        names = [_name(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in tool]
        raise ValueError(f"{where}: joints {names} hang below the chain to '{site}' (a tool's, e.g. a "
                         f"gripper's); fdc_jax needs a serial chain: lock them (lock_tool_joints=True)")
    apart = _apart(m, other, int(m.site_bodyid[sid]))
    check_chain(m, chain, [j for j in other if j not in apart], site, where)
    if tool or apart:
        notes += mjx_fit(spec, m)  # before the joints go: their tendons, equalities and actuators go too
        _remove_joints(spec, m, tool + apart)
        if tool:
            notes.append(f"locked the joints {[_name(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in tool]} below the "
                         f"chain (a tool's, e.g. a gripper's) at qpos0")
        if apart:
            bodies = sorted({_name(m, mujoco.mjtObj.mjOBJ_BODY, int(m.jnt_bodyid[j])) for j in apart})
            notes.append(f"welded the bodies {bodies}, not attached to the arm (a scene's objects or another "
                         f"arm), where they are at qpos0")
        m = spec.compile()
    try:
        mjx.put_model(m)
    except NotImplementedError as exc:
        more = mjx_fit(spec, m)
        if not more:
            raise ValueError(f"{where}: MJX cannot take it ({' '.join(str(exc).split())})") from None
        notes += more
        m = spec.compile()
        try:
            mjx.put_model(m)
        except NotImplementedError as exc2:
            raise ValueError(f"{where}: MJX cannot take it even without what FDC does not use "
                             f"({' '.join(str(exc2).split())})") from None
    return ArmModel(m, tuple(notes))


def notes_line(notes: tuple[str, ...]) -> str:
    """The one line that says what loading dropped (empty when nothing was)."""
    if not notes:
        return ""
    return "dropped what MJX cannot take and FDC does not use: " + "; ".join(notes)
