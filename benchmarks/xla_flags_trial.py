"""XLA:CPU compiler flags against the default, on the vmapped FDC rollout (measured, none kept).

    python benchmarks/xla_flags_trial.py [--batch 1024] [--steps 400] [--rounds 3] [--variant nominal]

XLA_FLAGS is read once, when JAX starts its backend, so every flag set runs in its own child
process: the same `lax.scan` of `--steps` vmapped FDC steps (JD+CFS, the paper's gains, chain
backend, float64, one device) at `--batch` states, compiled, run once, then timed 5 times (median).
The flag sets run in `--rounds` interleaved rounds, so drift of the host hits each alike; the
table gives the median over rounds of steps/s, its ratio to the default's, and whether the final
states agree with the default's (the fast-math set may change them).

The flags are those of this jaxlib's XLA that change how the CPU backend fuses and emits the
step: YNNPACK/XNNPACK fusions of dots, elementwise ops and reductions, the greedy XNNPACK graph
fusion, the oneDNN thunks, the older (non-fusion-emitter) code generator, the FAST_RUNTIME
preset, and fast math. A flag this jaxlib does not know is skipped (an unknown flag is fatal).
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
from pathlib import Path

FLAG_SETS = {
    "default": "",
    "ynn dot,eltwise,reduce": "--xla_cpu_experimental_ynn_fusion_type=dot,eltwise,reduce",
    "ynn eltwise": "--xla_cpu_experimental_ynn_fusion_type=eltwise",
    "xnn dot,eltwise,reduce": "--xla_cpu_experimental_xnn_fusion_type=dot,eltwise,reduce",
    "xnn graph greedy": "--xla_cpu_experimental_xnn_graph_fusion_mode=XNN_GRAPH_FUSION_MODE_GREEDY",
    "no xnnpack": "--xla_cpu_use_xnnpack=false",
    "onednn": "--xla_cpu_use_onednn=true",
    "no fusion emitters": "--xla_cpu_use_fusion_emitters=false",
    "FAST_RUNTIME preset": "--xla_cpu_opt_preset=CPU_OPT_PRESET_FAST_RUNTIME",
    "fast math": "--xla_cpu_enable_fast_math=true",
}

CHILD = r"""
import sys, time, statistics
import jax
jax.config.update("jax_enable_x64", True)
import jax.numpy as jnp
import numpy as np
from fdc_jax.model.robot import load_robot
from fdc_jax.control.config import mode
from fdc_jax.control.fdc import fdc
from fdc_jax.control.gains import paper
from fdc_jax.control.targets import TargetSample
batch, steps, variant = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3]
nominal = load_robot()
real = load_robot("models/indy7_real.xml") if variant == "nric" else None
ctrl = fdc(nominal, real, paper(), mode("JD+CFS", backend="chain", nric=variant == "nric"))
q0 = jnp.array([0.1, 0.2, -1.5, 0.3, -1.4, 0.2])
z = jnp.zeros(3)
target = TargetSample(p=jnp.array([0.3, 0.1, 0.6]), R=jnp.eye(3), v=z, w=z, a=z, dw=z)
states = jax.vmap(ctrl.init)(q0 + 0.01 * jnp.sin(jnp.arange(batch * 6.0).reshape(batch, 6)))
def run(s):
    body = lambda c, _: (jax.vmap(lambda x: ctrl.step(x, target)[0])(c), None)
    return jax.lax.scan(body, s, None, length=steps)[0]
compiled = jax.jit(run).lower(states).compile()
out = jax.block_until_ready(compiled(states))
times = []
for _ in range(5):
    t0 = time.perf_counter(); jax.block_until_ready(compiled(states)); times.append(time.perf_counter() - t0)
np.save(sys.argv[4], np.asarray(out.q))
print("RESULT", batch * steps / statistics.median(times))
"""


def known(flag: str) -> bool:
    """Whether this jaxlib's XLA knows the flag's name (`fdc_jax.common.devices._xla_knows`)."""
    from fdc_jax.common.devices import _xla_knows
    return not flag or _xla_knows(flag.split("=", 1)[0].lstrip("-"))


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--batch", type=int, default=1024)
    ap.add_argument("--steps", type=int, default=400)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--variant", default="nominal", choices=["nominal", "nric"])
    ap.add_argument("--out", default="/tmp/xla_flags_trial", help="folder for the children's final states")
    ap.add_argument("--only", nargs="+", choices=list(FLAG_SETS), help="run only these flag sets (default is added)")
    args = ap.parse_args(argv)
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    import jax
    jax.config.update("jax_enable_x64", True)
    import numpy as np
    from _common import load_line, machine
    print(machine(), load_line())
    print(f"{args.variant} FDC rollout, float64, batch {args.batch} x {args.steps} steps, one device, "
          f"{args.rounds} interleaved rounds, median of 5 timings each")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    sets = {k: v for k, v in FLAG_SETS.items() if known(v) and (not args.only or k in args.only or k == "default")}
    skipped = sorted(k for k in set(FLAG_SETS) - set(sets) if not args.only or k in args.only)
    rates = {k: [] for k in sets}
    env = {**os.environ, "JAX_PLATFORMS": "cpu"}
    env.pop("XLA_FLAGS", None)
    for r in range(args.rounds):
        for name, flag in sets.items():
            res = subprocess.run([sys.executable, "-c", CHILD, str(args.batch), str(args.steps), args.variant,
                                  str(out / f"{name.replace(' ', '_')}.npy")],
                                 env={**env, **({"XLA_FLAGS": flag} if flag else {})}, capture_output=True, text=True,
                                 cwd=Path(__file__).resolve().parent.parent)
            line = [x for x in res.stdout.splitlines() if x.startswith("RESULT")]
            if res.returncode or not line:
                raise SystemExit(f"{name}: child failed: {res.stderr.strip().splitlines()[-1:]}")
            rates[name].append(float(line[0].split()[1]))
            print(f"  round {r + 1} {name:24s} {rates[name][-1]:12,.0f} steps/s", flush=True)
    ref = np.load(out / "default.npy")
    base = statistics.median(rates["default"])
    print(f"\n| flags | XLA_FLAGS | steps/s (median of {args.rounds}) | vs default | final q vs default |")
    print("|---|---|---|---|---|")
    for name, flag in sets.items():
        q = np.load(out / f"{name.replace(' ', '_')}.npy")
        diff = float(np.max(np.abs(q - ref)))
        med = statistics.median(rates[name])
        print(f"| {name} | `{flag or '-'}` | {med:,.0f} | {med / base:.2f} | "
              f"{'identical' if diff == 0 else f'{diff:.1e} rad'} |")
    if skipped:
        print(f"skipped (unknown to this jaxlib): {', '.join(skipped)}")


if __name__ == "__main__":
    main()
