"""Load a serial-chain arm into MJX and describe it: the `Robot` pytree and its `RobotTerms`.

A `Robot` holds the `mjx.Model` (its array fields are traced, so studies can vmap over masses,
inertias, damping or a payload) and the static structure the dynamics need (which body each joint
moves, which bodies each joint carries, where the end-effector site sits).
"""

from __future__ import annotations

import dataclasses
import functools
import os
from pathlib import Path
from typing import NamedTuple

import jax
import jax.numpy as jnp
import mujoco

from fdc_jax.model import linalg
from fdc_jax.model._mjx import mjx
from fdc_jax.model.model_numbers import check_numbers, mujoco_warnings
from fdc_jax.model.published import ArmModel, chain_joints, check_chain, compile_arm, site_or_error

MODELS_DIR = Path(__file__).resolve().parents[2] / "models"
NOMINAL_MODEL = MODELS_DIR / "indy7.xml"
REAL_MODEL = MODELS_DIR / "indy7_real.xml"


class RobotTerms(NamedTuple):
    """Kinematic and dynamic terms at (q, qdot) of an nv-joint arm (nv = 6 for the Indy7)."""

    p: jax.Array  # (3,) end-effector (site) position, world frame [m]
    R: jax.Array  # (3, 3) end-effector orientation, world frame
    J: jax.Array  # (6, nv) geometric Jacobian, linear rows first, world frame
    Jdot_qdot: jax.Array  # (6,) Jdot(q, qdot) qdot: site acceleration at qddot = 0
    M: jax.Array  # (nv, nv) joint-space inertia, armature included
    coriolis: jax.Array  # (nv,) C(q, qdot) qdot
    gravity: jax.Array  # (nv,) g(q)
    det_J: jax.Array  # () the paper's |J| (eq. 17): det J (nv = 6), else w = sqrt(det(J J^T))


def singularity_measure(J: jax.Array) -> jax.Array:
    """The |J| of eq. (17): det J for a square J, else the manipulability w = sqrt(det(J J^T)).

    For a square J, sqrt(det(J J^T)) = |det J|, so w is the paper's measure for any arm; a 6 x nv
    Jacobian with nv > 6 (a redundant arm) has no determinant. det J keeps its sign (as the paper's
    plots), w is >= 0; eq. (17) uses the square, where the two agree. The branch is on the static
    shape, so a 6-DOF arm computes exactly det J. Both use the unrolled kernels of
    `fdc_jax.model.linalg` (no per-member LAPACK call under vmap); the square root is guarded
    (double `where`): its gradient at w = 0 is taken as 0.

    Args:
      J: (..., 6, nv) geometric Jacobian, linear rows first.

    Returns:
      (...,) det J (square J) or w >= 0.
    """
    if J.shape[-1] == J.shape[-2]:
        return linalg.det(J)
    return linalg.manipulability(J)


FRICTION_VELOCITY = 0.01  # [rad/s] width of the smooth Coulomb friction, tanh(qdot / v)


@functools.partial(
    jax.tree_util.register_dataclass,
    data_fields=["model"],
    meta_fields=["path", "site_id", "site_body", "dof_body", "carries", "body_parent", "name", "site",
                 "friction_velocity", "notes"],
)
@dataclasses.dataclass(frozen=True)
class Robot:
    """A serial hinge chain (nv joints) with an end-effector site, as MJX state plus static structure."""

    model: mjx.Model  # traced array fields (body_mass, body_inertia, dof_damping, ...)
    path: str  # the model file, for MuJoCo C cross-checks
    site_id: int  # end-effector site
    site_body: int  # body that carries the site
    dof_body: tuple[int, ...]  # (nv,) body moved by each hinge
    carries: tuple[tuple[bool, ...], ...]  # (nbody, nv): joint j moves body b
    body_parent: tuple[int, ...]  # (nbody,)
    name: str
    site: str = "tcp"  # end-effector name: a site, or a body (URDF link) given a site at its origin
    friction_velocity: float = FRICTION_VELOCITY  # [rad/s] v of the smooth Coulomb friction tanh(qdot / v)
    notes: tuple[str, ...] = ()  # what loading dropped to fit MJX and FDC (`fdc_jax.model.published`)

    @property
    def nv(self) -> int:
        return len(self.dof_body)

    def replace_model(self, **fields) -> "Robot":
        """A copy with some `mjx.Model` fields replaced (e.g. `body_mass=...`): vmappable.

        Concrete arrays are placed like the fields they replace, so a jitted function that has seen
        this robot does not compile a second version for the edited one.
        """
        placed = {}
        for k, v in fields.items():
            old = getattr(self.model, k)
            if isinstance(v, jax.core.Tracer) or not isinstance(old, jax.Array):
                placed[k] = v
            else:
                placed[k] = jax.device_put(jnp.asarray(v, dtype=old.dtype), old.sharding)
        return dataclasses.replace(self, model=self.model.replace(**placed))

    def mj_model(self) -> mujoco.MjModel:
        """The MuJoCo C model this robot was loaded from (cached per file and end effector), or the
        one it was built from in memory (`robot_from_mj_model`, e.g. a derived real plant)."""
        built = _BUILT_MODELS.get((self.path, self.site))
        return built if built is not None else _load_mj_model(self.path, self.site)


_BUILT_MODELS: dict[tuple[str, str], mujoco.MjModel] = {}  # robots made from an MjModel in memory


def _spec_without_meshes(path: str) -> mujoco.MjSpec:
    """A URDF as an `MjSpec` that keeps every link as a body and drops the mesh geometry.

    MuJoCo merges links attached by fixed joints into their parents unless the file says
    ``<mujoco><compiler fusestatic="false"/></mujoco>``; the end-effector link (a URDF has no
    sites) would vanish with them, so fusing is switched off here whatever the file says. Meshes
    are removed (mesh geoms and assets): the dynamics read only the links' ``<inertial>``, and
    ROS ``package://`` paths rarely resolve outside a ROS workspace. A link without
    ``<inertial>`` is massless, as in URDF.
    """
    spec = mujoco.MjSpec.from_file(path)
    spec.compiler.fusestatic = False
    for g in list(spec.geoms):
        if g.type == mujoco.mjtGeom.mjGEOM_MESH:
            spec.delete(g)
    for mesh in list(spec.meshes):
        spec.delete(mesh)
    return spec


@functools.lru_cache(maxsize=16)
def _load_arm(path: str, site: str = "tcp", lock_tool_joints: bool = True) -> ArmModel:
    """The MuJoCo C model of `path` with an end-effector site named `site`, fit for MJX and FDC.

    The file goes through `model_spec` (a site `site` at the origin of the body of that name if the
    file has no such site; for a URDF, the link) and `fdc_jax.model.published.compile_arm` (what
    MJX cannot take and FDC does not use dropped, a tool's joints locked), so both backends and
    MuJoCo C see the same model. A model that needs none of it compiles as the file says. Its
    numbers are checked (`fdc_jax.model.model_numbers.check_numbers`: no NaN or infinity, no
    negative armature, damping or friction loss); what MuJoCo warns while reading and compiling it
    becomes one note instead of lines on the terminal and a MUJOCO_LOG.TXT in the working directory.
    """
    where = f"model {path}"
    with mujoco_warnings() as said:
        arm = compile_arm(model_spec(path, site), site, where, lock_tool_joints)
    check_numbers(arm.model, where)
    if said:
        arm = arm._replace(notes=arm.notes + (f"MuJoCo warned: {'; '.join(dict.fromkeys(said))}",))
    return arm


def _load_mj_model(path: str, site: str = "tcp") -> mujoco.MjModel:
    """The compiled model of `_load_arm`."""
    return _load_arm(path, site).model


def model_spec(path: str, site: str = "tcp") -> mujoco.MjSpec:
    """The `MjSpec` of an MJCF or URDF file with an end-effector site `site`.

    The site is added at the origin of the body of that name if the file has no such site (URDF:
    `_spec_without_meshes`). The spec is the file as written: `_load_arm` compiles it for FDC.

    Args:
      path: MJCF or URDF file.
      site: end-effector site, or body whose origin becomes it.

    Returns:
      The `mujoco.MjSpec`, with the site.
    """
    spec = _spec_without_meshes(path) if str(path).lower().endswith(".urdf") else mujoco.MjSpec.from_file(str(path))
    body = spec.body(site)
    if body is not None and spec.site(site) is None:
        body.add_site(name=site)
    return spec


def _validate_chain(m: mujoco.MjModel, site: str, path: str) -> tuple[int, int]:
    """Check that `m` is a serial chain of hinge joints ending in `site`; return (site id, body)."""
    where = f"model {path}"
    sid = site_or_error(m, site, where)
    chain, tool, other = chain_joints(m, int(m.site_bodyid[sid]))
    check_chain(m, chain, other + tool, site, where)
    return int(sid), int(m.site_bodyid[sid])


def float32_note(robot: Robot) -> str:
    """A one-line caution where `robot` is held in float32 and float32 is not shown to agree with float64 for it:
    a redundant arm (more than 6 joints), whose null-space projector float32 regularises with a larger floor
    (`fdc_jax.control.nullspace`), which on the iiwa14's singular crossings moved the peak ratios by up to 51 %
    and the peak position error by 9 % (benchmarks/precision.py --model models/iiwa14.xml, benchmarks/RESULTS.md);
    empty otherwise."""
    if robot.nv <= 6 or robot.model.body_mass.dtype != jnp.float32:
        return ""
    return (f"float32 is not shown to agree with float64 on a {robot.nv}-joint arm: it regularises the null-space "
            "projector more strongly near a singularity, which on the iiwa14's crossings moved peak ratios by up to "
            "51 % (benchmarks/RESULTS.md); judge in float64")


def load_robot(path: str | os.PathLike = NOMINAL_MODEL, site: str = "tcp",
               dtype=None, nv: int | None = None, lock_tool_joints: bool = True) -> Robot:
    """Load an MJCF/URDF hinge chain with end effector `site` as a `Robot`.

    `site` names a site, or else a body (a URDF link: URDF has no sites), whose origin becomes the
    end effector (see `_load_mj_model`).

    Args:
      path: MJCF or URDF file (default: models/indy7.xml).
      site: end-effector site or body name.
      dtype: float dtype of the model fields (float32 for speed, float64 for validation; default:
        JAX's default float).
      nv: expected joint count, or None for any.
      lock_tool_joints: lock a tool's joints below the chain (a gripper's fingers) at qpos0; False:
        refuse them (`fdc_jax.model.published.compile_arm`).

    Returns:
      The `Robot`; `Robot.notes` lists what loading dropped to fit MJX and FDC (empty for a model
      taken as written).

    Raises:
      ValueError: (one line, naming the problem) if the file is missing, malformed, or not a serial
        chain of hinge joints carrying the end effector (with `nv` joints, if given): a missing end
        effector lists the model's sites and bodies, extra joints are named.
    """
    path = str(Path(path).resolve())
    arm = _checked_load(path, site, lock_tool_joints)
    return _robot(arm.model, path, site, dtype, nv, arm.notes)


def _checked_load(path: str, site: str, lock_tool_joints: bool = True) -> ArmModel:
    """`_load_arm`, its errors as one line naming the file."""
    if not os.path.isfile(path):
        raise ValueError(f"model file not found: {path}")
    try:
        return _load_arm(path, site, lock_tool_joints)
    except Exception as exc:  # mujoco raises ValueError with a multi-line compiler message
        msg = " ".join(str(exc).split())
        if isinstance(exc, ValueError) and msg.startswith(f"model {path}"):
            raise ValueError(msg) from None
        if "mass and inertia of moving bodies" in msg:  # MuJoCo names the body, not why it has none
            msg += (" (a link without <inertial> in a URDF, or a body with neither <inertial> nor massive geoms: "
                    "the dynamics need every moving link's mass and inertia)")
        raise ValueError(f"model {path} could not be loaded: {msg}") from None


def chain_nv(path: str | os.PathLike = NOMINAL_MODEL, site: str = "tcp") -> int:
    """The joint count of a model file, validated as `load_robot` does (without building MJX state).

    Args:
      path: MJCF or URDF file.
      site: end-effector site or body name.

    Returns:
      nv, the number of hinge joints.

    Raises:
      ValueError: as `load_robot`.
    """
    path = str(Path(path).resolve())
    m = _checked_load(path, site).model
    _validate_chain(m, site, path)
    return int(m.nv)


def robot_from_mj_model(m: mujoco.MjModel, key: str, site: str = "tcp", dtype=None,
                        nv: int | None = None) -> Robot:
    """A `Robot` of an `MjModel` built in memory (validated like `load_robot`).

    Args:
      m: the compiled model; `Robot.mj_model()` returns it.
      key: stands for the file name in messages and in `Robot.path`; not the path of a file, whose
        robots would then all get `m` from `Robot.mj_model()` (a derived plant: "arm.xml#derived-real").
      site: end-effector site or body name.
      dtype: float dtype of the model fields (default: JAX's default float).
      nv: expected joint count, or None for any.

    Returns:
      The `Robot`.

    Raises:
      ValueError: as `load_robot`.
    """
    if Path(key).is_file():
        raise ValueError(f"robot_from_mj_model: key {key!r} is a model file; a model built in memory needs a key "
                         f"of its own (e.g. {key + '#variant'!r}), or it would stand for that file's model")
    robot = _robot(m, key, site, dtype, nv)
    _BUILT_MODELS[(key, site)] = m
    return robot


def _robot(m: mujoco.MjModel, path: str, site: str, dtype, nv: int | None, notes: tuple[str, ...] = ()) -> Robot:
    sid, sbody = _validate_chain(m, site, path)
    if nv is not None and m.nv != nv:
        raise ValueError(f"model {path}: expected a {nv}-DOF hinge chain, got {m.nv} hinge joints")
    mx = mjx.put_model(m, device=jax.local_devices()[0])  # MJX's default, jax.devices()[0], is process 0's
    if dtype is not None:
        mx = cast_model(mx, dtype)
    dof_body = tuple(int(b) for b in m.jnt_bodyid)
    carries = []
    for b in range(m.nbody):
        anc, x = set(), b
        while x != 0:
            anc.add(x)
            x = int(m.body_parentid[x])
        carries.append(tuple(db in anc for db in dof_body))
    return Robot(model=mx, path=path, site_id=sid, site_body=sbody, dof_body=dof_body,
                 carries=tuple(carries), body_parent=tuple(int(p) for p in m.body_parentid),
                 name=Path(path).stem, site=site, notes=notes)


def cast_model(mx: mjx.Model, dtype) -> mjx.Model:
    """Cast the floating-point array fields of an `mjx.Model` (and its options) to `dtype`.

    Args:
      mx: the MJX model.
      dtype: target float dtype.

    Returns:
      The cast `mjx.Model`; integer fields unchanged.
    """
    def cast(x):
        if isinstance(x, jax.Array) and jnp.issubdtype(x.dtype, jnp.floating):
            return x.astype(dtype)
        return x
    return jax.tree_util.tree_map(cast, mx)


def with_payload(robot: Robot, mass, com=None, inertia=None, body: str = "payload") -> Robot:
    """Set the payload body's mass [kg], COM [m, body frame] and principal inertia [kg m^2].

    Traceable in every argument, so a study can vmap over payloads.

    Args:
      robot: the arm; its model needs a body named `body` (models/indy7_real.xml has one on the
        flange).
      mass: () payload mass [kg].
      com: (3,) centre of mass, body frame [m], or None to keep it.
      inertia: (3,) principal inertia [kg m^2], or None to keep it.
      body: name of the payload body.

    Returns:
      The `Robot` with the payload set.

    Raises:
      ValueError: if the model has no body named `body`.
    """
    bid = mujoco.mj_name2id(robot.mj_model(), mujoco.mjtObj.mjOBJ_BODY, body)
    if bid < 0:
        raise ValueError(f"model {robot.path} has no payload body named '{body}'")
    mx = robot.model
    fields = {"body_mass": mx.body_mass.at[bid].set(mass)}
    if com is not None:
        fields["body_ipos"] = mx.body_ipos.at[bid].set(jnp.asarray(com))
    if inertia is not None:
        fields["body_inertia"] = mx.body_inertia.at[bid].set(jnp.asarray(inertia))
    return robot.replace_model(**fields)
