"""The `fdc-jax` command.

    fdc-jax reproduce [--out DIR] [--quick]       the paper's figures and Table I, beside the peers
    fdc-jax simulate --trajectory FILE.npz ...    one controller on one trajectory
    fdc-jax gains [--model M --limits L] [--out G.json]  gains for an arm and its limits (ours), checked
    fdc-jax sweep CONFIG [--out DIR] [--resume]   a resumable gain sweep (Parquet), a device per core
    fdc-jax tune CONFIG [--out DIR] [--resume]    gradient tuning with optax (resumable)
    fdc-jax frontier SWEEP_DIR --out DIR          a sweep's Pareto set, hypervolume and IGD+ (JSON, chart)
    fdc-jax terms                                 an arm's robot terms at home (the Indy7's singular poses)
    fdc-jax paths --model M --limits L --out DIR  an arm's singularity-crossing paths (.npz) and index
    fdc-jax study --model M --out DIR [--resume]  the whole gain study of an arm (fdc_jax.cli.study)

Bad input ends with one line on stderr and exit code 2; no traceback.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from fdc_jax.cli.arm import add_arm_options, load_arm
from fdc_jax.common.devices import ENV as ENV_CPU_DEVICES, set_cpu_devices

EXIT_USAGE = 2
EXIT_PEER_LOST = 1  # a distributed sweep lost a peer process: resume it


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2 (argparse's own convention)
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message}\n")


def _run_dtype(args) -> str:
    """The precision the command computes in: a sweep's or tuning's config's study.dtype (read from the
    TOML before JAX starts; a config that does not parse is reported later, by its reader), else --dtype."""
    if args.command in ("sweep", "tune"):
        import tomllib
        try:
            study = tomllib.loads(Path(args.config).read_text()).get("study", {})
            return study.get("dtype", "float64") if isinstance(study, dict) else "float64"
        except (OSError, ValueError, UnicodeDecodeError):
            return "float64"
    return args.dtype


def _setup_jax(dtype: str) -> None:
    import jax
    jax.config.update("jax_enable_x64", dtype == "float64")
    cache = os.environ.get("FDC_JAX_CACHE_DIR", str(Path.home() / ".cache" / "fdc_jax" / "jax"))
    try:
        Path(cache).mkdir(parents=True, exist_ok=True)
        jax.config.update("jax_compilation_cache_dir", cache)
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)
    except OSError:
        pass  # the cache only saves time


def _cmd_terms(args) -> int:
    import jax.numpy as jnp
    import numpy as np
    from fdc_jax.model.ik import home_posture
    from fdc_jax.model.terms import robot_terms
    arm = load_arm(args, need_limits=False)  # terms only shows the limits: an arm of 7 joints needs none
    robot = arm.nominal
    if args.model is None:  # the Indy7's home and its three singular postures [deg]
        poses = {"home": [0, 0, -90, 0, -90, 0], "wrist (q5=0)": [0, 0, -90, 0, 0, 0],
                 "elbow (q3=0)": [0, 30, 0, 0, -90, 0], "shoulder": [0, 30, -70.01, 0, -90, 0]}
    else:  # any arm: its home posture and the zero posture
        poses = {"home": np.degrees(home_posture(robot)).round(4).tolist(), "zero": [0.0] * robot.nv}
    np.set_printoptions(precision=4, suppress=True, linewidth=120)
    measure = "det J" if robot.nv == 6 else "w = sqrt(det J J^T)"
    print(f"model {robot.path} ({robot.name}), {robot.nv} hinge joints, end effector '{args.site}', "
          f"limits {arm.limits_source}")
    for name, deg in poses.items():
        t = robot_terms(robot, jnp.deg2rad(jnp.asarray(deg, float)), jnp.zeros(robot.nv))
        sv = np.linalg.svd(np.asarray(t.J), compute_uv=False)
        print(f"\n{name}: q = {deg} deg")
        print(f"  p = {np.asarray(t.p)} m   {measure} = {float(t.det_J):+.6f}   sigma_min(J) = {sv[-1]:.2e}")
        print(f"  g(q) = {np.asarray(t.gravity)} N m")
        print(f"  diag M = {np.diag(np.asarray(t.M))} kg m^2")
    return 0


def _cmd_gains(args) -> int:
    from fdc_jax.cli.gains import run_gains
    return run_gains(args)


def _cmd_simulate(args) -> int:
    from fdc_jax.cli.simulate import run_simulate
    return run_simulate(args)


def _cmd_reproduce(args) -> int:
    from fdc_jax.paper.report import format_report
    from fdc_jax.paper.reproduce import run_reproduce
    summary = run_reproduce(Path(args.out), quick=args.quick, progress=not args.no_progress)
    print(format_report(summary, Path(args.out)))
    return 0


def _cmd_sweep(args) -> int:
    from fdc_jax.studies.sweep import PeerLost, init_distributed, run_sweep
    from fdc_jax.studies.config_reader import load_study_config
    distributed = args.distributed
    if args.coordinator is None and (args.num_processes is not None or args.process_id is not None):
        raise ValueError("--num-processes and --process-id need --coordinator HOST:PORT")
    if args.coordinator is not None:
        if args.num_processes is None or args.process_id is None:
            raise ValueError("--coordinator needs --num-processes and --process-id")
        host, _, port = args.coordinator.rpartition(":")
        if not host or not port.isdigit():
            raise ValueError(f"--coordinator must be HOST:PORT, got '{args.coordinator}'")
        if not 0 <= args.process_id < args.num_processes:
            raise ValueError(f"--process-id must be in [0, --num-processes), got process_id={args.process_id}, "
                             f"num_processes={args.num_processes}")
        distributed = {"coordinator_address": args.coordinator, "num_processes": args.num_processes,
                       "process_id": args.process_id}
    if distributed:
        init_distributed(distributed)  # before the config builds any array
    cfg = load_study_config(args.config)
    out = Path(args.out or Path("out") / Path(args.config).stem)
    try:
        path = run_sweep(cfg, out, resume=args.resume, progress=not args.no_progress, overwrite=args.overwrite,
                         distributed=distributed)
    except PeerLost as exc:
        # One line, then out at once: jax.distributed's shutdown at exit would wait for the lost peer,
        # then abort with the runtime's logs.
        print(f"fdc-jax sweep: error: {exc}", file=sys.stderr, flush=True)
        sys.stdout.flush()
        os._exit(EXIT_PEER_LOST)
    print(f"results: {path}")
    return 0


def _cmd_tune(args) -> int:
    from fdc_jax.studies.config_reader import load_study_config
    from fdc_jax.studies.tune_run import run_tune
    cfg = load_study_config(args.config)
    out = Path(args.out or Path("out") / Path(args.config).stem)
    result = run_tune(cfg, out, progress=not args.no_progress, resume=args.resume)
    print(f"tuned gains: {result if isinstance(result, (str, Path)) else out}")
    return 0


def _add_frontier(sub) -> None:
    from fdc_jax.cli.frontier import add_frontier_command
    add_frontier_command(sub)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the fdc-jax command and its sub-commands.

    Returns:
      The `argparse.ArgumentParser`; bad input prints one stderr line and exits with code 2.
    """
    p = _Parser(prog="fdc-jax", description="Forward dynamics-based control near singularities: "
                "the paper's results, simulations, gain sweeps and tuning, for any serial arm.",
                epilog="Compiled programs are cached in $FDC_JAX_CACHE_DIR (default ~/.cache/fdc_jax/jax).")
    p.add_argument("--dtype", choices=["float64", "float32"], default="float64",
                   help="floating point precision of reproduce/simulate (default float64); "
                        "sweep and tune take theirs from the config's study.dtype")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    r = sub.add_parser("reproduce", help="regenerate Fig. 4, 6, 7, 8 and Table I beside the peers")
    r.add_argument("--out", default="out/reproduce", help="output directory (default out/reproduce)")
    r.add_argument("--quick", action="store_true", help="short horizons, for CI")
    r.add_argument("--no-progress", action="store_true")
    r.set_defaults(fn=_cmd_reproduce)

    s = sub.add_parser("simulate", help="run one controller on one trajectory file")
    s.add_argument("--trajectory", required=True, help=".npz with t, p, quat [w,x,y,z] (optional v, w, q0 (nv,))")
    s.add_argument("--controller", default="fdc", choices=["fdc", "hinf", "dls", "dls_adaptive", "jt", "qp", "pink", "drake"])
    s.add_argument("--mode", default=None, help="FDC variant: Simple, JD, JD+CFS, FDC "
                   "(default: the --gains file's controller, else JD+CFS)")
    s.add_argument("--saturation", default=None,
                   help="override: none, paper, continuous, smooth, constraint, constraint_smooth")
    s.add_argument("--governor", default=None, choices=["none", "clip", "scale", "jerk"],
                   help="impose the --limits on the nominal acceleration (control.governor)")
    s.add_argument("--jerk-time", type=float, default=None,
                   help="governor jerk: seconds to ramp an acceleration from 0 to its limit (default 0.05)")
    s.add_argument("--margin", type=float, default=None,
                   help="fraction of the limits the governor and constraint saturations keep (default 0.95)")
    s.add_argument("--governor-range-torque", action="store_true",
                   help="ours: the governor also brakes before the joint ranges and keeps |tau| <= margin x tau_max "
                        "(the model's or the --limits file's; control.governor_limits)")
    s.add_argument("--nric", action="store_true", help="drive the arm's real plant (see --real-model) through NRIC")
    s.add_argument("--start", default=None, choices=["rest", "held"],
                   help="with --nric: the NRIC integral at t = 0, zero (rest, the default) or the value that holds "
                        "the real plant at q0 against its own gravity and payload (held, ours: control.nric)")
    s.add_argument("--gains", help="GAINS.json (from `fdc-jax gains`); default: what `fdc-jax gains` recommends for the "
                   "arm and limits, its refinement included (computed once, then cached; the paper's gains for the "
                   "Indy7 at eq. (24))")
    s.add_argument("--no-refine", action="store_true",
                   help="without --gains, the derived gains at our rule's point, not refined on the arm's paths")
    add_arm_options(s, real=True)
    s.add_argument("--out", help="write the metrics JSON here (default: print it)")
    s.add_argument("--trace", help="write the step log (.npz)")
    s.add_argument("--plot", help="write a figure of errors and joint rates (.png)")
    s.add_argument("--animate", help="write an animation of the arm (.gif, or .mp4 with ffmpeg)")
    s.set_defaults(fn=_cmd_simulate)

    g = sub.add_parser("gains", help="the recommended gains as JSON: the paper's (Indy7, eq. 24), or derived "
                       "for --model / --limits by our sizing rule and checked on held-out paths of the arm")
    g.add_argument("--out", help="file to write (default: print)")
    g.add_argument("--refine", action=argparse.BooleanOptionalAction, default=None,
                   help="derived gains refined by a short study on the arm's own paths (48 sets of a, b0, f_cut "
                   "around our rule's, fdc_jax.studies.sizing_refine; default on, --no-refine keeps the rule's)")
    g.add_argument("--no-check", action="store_true",
                   help="derived gains without the check on held-out paths of the arm (seconds instead of a minute)")
    add_arm_options(g, real=True)
    g.set_defaults(fn=_cmd_gains)

    w = sub.add_parser("sweep", help="run a gain sweep from a TOML study config")
    w.add_argument("config")
    w.add_argument("--out", help="result directory (default out/<config name>)")
    w.add_argument("--resume", action="store_true", help="continue a killed run without repeating rows")
    w.add_argument("--overwrite", action="store_true", help="replace an existing result directory")
    w.add_argument("--distributed", action="store_true",
                   help="call jax.distributed.initialize() first (one process per host)")
    w.add_argument("--coordinator", help="HOST:PORT of process 0 (jax.distributed without a cluster manager)")
    w.add_argument("--num-processes", type=int, help="with --coordinator: how many processes")
    w.add_argument("--process-id", type=int, help="with --coordinator: this process's index")
    w.add_argument("--no-progress", action="store_true")
    w.add_argument("--cpu-devices", help="XLA devices the CPU is split into, each batch sharded over them: "
                   f"N or auto (one per core; the default of a one-process sweep, or ${ENV_CPU_DEVICES})")
    w.set_defaults(fn=_cmd_sweep)

    t = sub.add_parser("tune", help="gradient-tune the gains from a TOML study config")
    t.add_argument("config")
    t.add_argument("--out", help="result directory (default out/<config name>)")
    t.add_argument("--resume", action="store_true", help="continue a killed run from its last checkpoint")
    t.add_argument("--no-progress", action="store_true")
    t.set_defaults(fn=_cmd_tune)

    _add_frontier(sub)

    m = sub.add_parser("terms", help="print the arm's robot terms at its home posture (and the Indy7's singular poses)")
    add_arm_options(m)
    m.set_defaults(fn=_cmd_terms)
    _add_paths(sub)

    from fdc_jax.cli.study import add_study_parser
    add_study_parser(sub)
    return p


def _add_paths(sub) -> None:
    from fdc_jax.cli.paths import add_paths_parser
    add_paths_parser(sub)


def main(argv=None) -> int:
    """Run the fdc-jax command.

    A ValueError or OSError prints one stderr line and returns `EXIT_USAGE` (2); an interrupt
    returns 130.

    Args:
      argv: the arguments (default: sys.argv[1:]).

    Returns:
      The exit code.
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    if _run_dtype(args) == "float32":  # before JAX starts: XLA reads its flags once
        from fdc_jax.common.devices import use_gpu_float32_flags
        use_gpu_float32_flags()
    _setup_jax(args.dtype)
    try:
        cpu_devices = getattr(args, "cpu_devices", None) or os.environ.get(ENV_CPU_DEVICES)
        if cpu_devices is None and args.command == "sweep" and not (args.distributed or args.coordinator):
            cpu_devices = "auto"  # one process: a device per core (several processes share the cores)
        if cpu_devices:  # before any JAX computation: the split is fixed when JAX starts
            set_cpu_devices(cpu_devices)
        return args.fn(args)
    except (ValueError, OSError) as exc:
        msg = " ".join(str(exc).split()) or type(exc).__name__
        print(f"fdc-jax {args.command}: error: {msg}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print(f"fdc-jax {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
