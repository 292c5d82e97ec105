"""RobotTerms of both backends on the default JAX device against MuJoCo C on the host CPU.

float64: max |error| per field vs TOL_F64; float32: max |error| / max |entry| per field vs RTOL_F32, with the default matmul precision and with "highest". The reference states,
the MuJoCo C terms and the tolerances are `fdc_jax.model.mujoco_reference`'s, as in tests/model/test_robot.py.

    python benchmarks/gpu/terms_check.py      $N_STATES random states (default 256), $BACKENDS (default "chain mjx")
"""
import os

import jax

jax.config.update("jax_enable_x64", True)
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from fdc_jax.common.benchmarking import compile_iter, gpu_lock  # noqa: E402
from fdc_jax.model import mujoco_reference as tr  # noqa: E402  (the MuJoCo C reference and tolerances)
from fdc_jax.model.robot import NOMINAL_MODEL, REAL_MODEL, RobotTerms, load_robot  # noqa: E402
from fdc_jax.model.terms import robot_terms  # noqa: E402

N = int(os.environ.get("N_STATES", "256"))
print("device", jax.devices(), "N states", N, "tol f64", tr.TOL_F64, "rtol f32", tr.RTOL_F32, flush=True)


def make(backend):
    return jax.jit(lambda r, q, qd: jax.vmap(lambda q, qd: robot_terms(r, q, qd, backend=backend))(q, qd))


models = {"nominal": NOMINAL_MODEL, "real": REAL_MODEL}
BACKENDS = os.environ.get("BACKENDS", "chain mjx").split()
cases, builders = {}, {}


def builder(f, args, prec):
    def build():
        if prec == "highest":
            with jax.default_matmul_precision("highest"):
                return f.lower(*args)
        return f.lower(*args)
    return build


# order: chain before mjx, float64 before float32, real before nominal (MJX compiles the nominal model slowly)
for backend in BACKENDS:
    for dtype, seed in (("float64", 4), ("float32", 6)):
        q, qd = tr.random_states(seed=seed, n=N)
        if dtype == "float32":
            q, qd = q.astype(np.float32), qd.astype(np.float32)
        for mname in ("real", "nominal"):
            robot = load_robot(models[mname], dtype=jnp.dtype(dtype))
            for prec in (("default",) if dtype == "float64" else ("default", "highest")):
                key = (dtype, mname, backend, prec)
                args = (robot, jnp.asarray(q), jnp.asarray(qd))
                builders[key] = builder(make(backend), args, prec)
                cases[key] = (robot, q, qd, args)

refs = {}
ok_all, done = True, set()
print(f"{'dtype':8s} {'model':8s} {'backend':7s} {'matmul':8s} " + " ".join(f"{f:>10s}" for f in RobotTerms._fields)
      + "  verdict", flush=True)
for key, c, csec in compile_iter(builders, workers=6):
    if c is None:
        continue
    dtype, mname, backend, prec = key
    robot, q, qd, args = cases[key]
    if (dtype, mname) not in refs:  # MuJoCo C on the host CPU, float64
        refs[(dtype, mname)] = tr.mujoco_terms(robot.mj_model(), q.astype(np.float64), qd.astype(np.float64))
    want = refs[(dtype, mname)]
    with gpu_lock("terms_check"):
        got = jax.tree_util.tree_map(np.asarray, jax.block_until_ready(c(*args)))
    errs = []
    for name in RobotTerms._fields:
        g, w = np.asarray(getattr(got, name), np.float64), np.asarray(getattr(want, name))
        e = np.max(np.abs(g - w))
        errs.append(e if dtype == "float64" else e / np.max(np.abs(w)))
    tol = tr.TOL_F64 if dtype == "float64" else tr.RTOL_F32
    ok = max(errs) <= tol and all(str(getattr(got, f).dtype) == dtype for f in RobotTerms._fields)
    ok_all &= ok
    done.add(key)
    print(f"{dtype:8s} {mname:8s} {backend:7s} {prec:8s} " + " ".join(f"{e:10.2e}" for e in errs)
          + f"  {'PASS' if ok else 'FAIL'} (tol {tol:.0e} {'abs' if dtype == 'float64' else 'rel. to max |entry|'}; "
            f"compile {csec:.1f} s)", flush=True)
missing = [k for k in cases if k not in done]
if missing:
    print("NOT RUN:", missing)
print("terms_check overall:", "PASS" if ok_all and not missing else "FAIL", flush=True)
