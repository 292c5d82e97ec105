"""`fdc-jax simulate`: one controller on one trajectory file, metrics as JSON, optional trace and plot."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import jax
import numpy as np

from fdc_jax.cli.arm import load_arm, real_plant
from fdc_jax.cli.gains import derives
from fdc_jax.common.files import check_parent_writable
from fdc_jax.control.config import Governor, mode
from fdc_jax.control.gains import TASK_DIM
from fdc_jax.sim.metrics import to_dict


def _warn_beyond_range_torque(result: dict, hint: bool) -> None:
    """One stderr line for each of the joint ranges and torque limits the run left (eq. (3) bounds neither)."""
    margin, ratio = result.get("q_range_margin_deg"), result.get("tau_ratio_max")
    fix = "; --governor-range-torque (ours) keeps the nominal robot inside them" if hint else ""
    if margin is not None and min(margin) < 0:
        worst = int(np.argmin(margin))
        print(f"fdc-jax simulate: warning: joint {worst + 1} leaves its range by {-margin[worst]:.3g} deg "
              f"(q_range_margin_deg){fix}", file=sys.stderr)
    if ratio is not None and np.isfinite(ratio) and ratio > 1:
        print(f"fdc-jax simulate: warning: the torque reaches {ratio:.3g} x tau_max (tau_ratio_max){fix}",
              file=sys.stderr)


def _simulate_qp_peer(name, nominal, traj, limits, real):
    """The limits-aware QP peers ("qp": JAX, "pink": Pink, "drake": Drake), keeping the judged limits;
    on a real plant followed through NRIC with FDC's NRIC gains for the arm (`fdc_jax.studies.peer_gains`)."""
    from fdc_jax.control.baselines.drake_ik import drake_available
    from fdc_jax.control.baselines.pink_ik import pink_available
    from fdc_jax.sim.qp_peers import simulate_qp_jit, simulate_recorded
    from fdc_jax.studies.peer_gains import qp_peer_gains
    gains = qp_peer_gains(limits, nominal, real=real is not None)
    if name == "qp":
        return simulate_qp_jit(nominal, gains, traj, limits, real=real)
    why = pink_available() if name == "pink" else drake_available()
    if why is not None:
        raise ValueError(why)
    metrics, log, _ = simulate_recorded(name, nominal, gains, traj, limits, real=real)
    return metrics, log


def run_simulate(args) -> int:
    """Run `fdc-jax simulate`: one rollout, its metrics as JSON, and the optional trace, plot and animation.

    Args:
      args: the parsed options.

    Returns:
      The exit code, 0.

    Raises:
      ValueError: for bad input (caught by `main`: one stderr line, exit code 2).
    """
    from fdc_jax.sim import trajectories
    from fdc_jax.studies.recommended import recommended_gains
    from fdc_jax.sim.rollout import simulate_jit
    for path, what in ((args.out, "--out"), (args.trace, "--trace"), (args.plot, "--plot"),
                       (args.animate, "--animate")):
        check_parent_writable(path, what)
    if args.animate:
        from fdc_jax.paper.animation import check_animation_path
        check_animation_path(args.animate)
    nominal, limits, limits_source = load_arm(args)
    traj = trajectories.load_npz(args.trajectory, robot=nominal)
    offset = trajectories.start_offset(nominal, traj)
    if trajectories.starts_off_path(offset):
        print(f"fdc-jax simulate: warning: q0 starts {offset[0]:.3g} m, {offset[1]:.3g} rad off the first pose; "
              f"the controller regulates onto the path", file=sys.stderr)
    real, real_info = real_plant(args, nominal) if args.nric else (None, None)  # used (and reported) only with NRIC

    if args.controller == "fdc":
        saved, rec = {}, None
        if args.gains:
            from fdc_jax.studies.gains_file import controller_from_json
            saved = controller_from_json(args.gains)  # the controller the gains were chosen for
        elif derives(args, limits_source):  # what `fdc-jax gains` recommends for this arm and limits
            from fdc_jax.studies.recommended import recommendation
            rec = recommendation(limits, robot=nominal, real=real)  # NRIC sized to the plant it drives
            saved = dict(rec.controller)
        name = args.mode or saved.get("mode", "JD+CFS")
        saved.pop("mode", None)  # the rest are ControllerConfig fields
        if args.start is not None and not args.nric:
            raise ValueError("--start applies with --nric only (it sets the real plant's NRIC integral)")
        given = {"saturation": args.saturation, "governor": args.governor, "margin": args.margin,
                 "jerk_time": args.jerk_time, "governor_range_torque": True if args.governor_range_torque else None,
                 "start": args.start}
        overrides = {**saved, **{k: v for k, v in given.items() if v is not None}, "nric": bool(args.nric)}
        config = mode(name, **overrides)
        if args.gains:
            from fdc_jax.studies.gains_file import gains_from_json
            gains = gains_from_json(args.gains, dt=config.dt, impedance=config.impedance, nv=nominal.nv)
            gains_source = f"file {args.gains}"
        elif rec is not None:
            gains, gains_source = rec.gains, f"what `fdc-jax gains` recommends for this arm and limits: {rec.note}"
            if rec.derivation is not None and not getattr(args, "no_refine", False):  # the pick `fdc-jax gains` refines, cached
                from fdc_jax.cli.gains import cached_refinement
                from fdc_jax.studies.sizing_check import scaled_gains
                picked = cached_refinement(nominal, rec)
                if picked is not None:
                    gains = scaled_gains(gains, picked["factors"])
                    gains_source += f"; refined on the arm's own paths: {picked['pick']} (--no-refine: the rule's)"
        else:
            gains = recommended_gains(robot=nominal)  # the paper's gains: the Indy7 at eq. (24), the paper's setting
            gains_source = "the paper's gains (eqs. 23-25, f_cut = 300 N): the Indy7 at eq. (24), the paper's setting"
        metrics, log = simulate_jit(nominal, gains, traj, config, limits, real=real if args.nric else None)
        label = f"fdc {name}" + (f" + governor {config.governor}" if config.governor != Governor.NONE else "") + \
            (" (ours) with joint ranges and torque limits" if config.governor_range_torque else "") + \
            (" + NRIC" if args.nric else "") + (", held start (ours)" if config.start == "held" else "")
    else:
        from fdc_jax.control import baselines
        from fdc_jax.sim.rollout import simulate_baseline_jit
        if args.gains:
            raise ValueError("--gains applies to --controller fdc only; baselines use their documented defaults")
        for flag, v in (("--governor", args.governor), ("--margin", args.margin), ("--mode", args.mode),
                        ("--saturation", args.saturation), ("--jerk-time", args.jerk_time), ("--start", args.start),
                        ("--governor-range-torque", args.governor_range_torque or None)):
            if v is not None:
                raise ValueError(f"{flag} applies to --controller fdc only")
        plant = "real" if args.nric else "nominal"
        if nominal.nv < TASK_DIM:
            raise ValueError(f"--controller {args.controller} needs an arm of at least {TASK_DIM} joints; "
                             f"the model has {nominal.nv}: use --controller fdc")
        if args.controller in baselines.QP_PEERS:
            metrics, log = _simulate_qp_peer(args.controller, nominal, traj, limits, real if args.nric else None)
        else:
            gains = baselines.default_gains(args.controller, plant=plant, robot=nominal)
            metrics, log = simulate_baseline_jit(args.controller, nominal, gains, traj, limits,
                                                 real=real if args.nric else None)
        label = args.controller + (" + real plant" if args.nric else "")
        gains_source = "the baseline's documented defaults"
        if args.controller in baselines.QP_PEERS:
            gains_source = "the QP peer's defaults at 0.95 x the limits" + \
                ("; NRIC: FDC's gains for the arm and limits" if args.nric else "")
    result = {"controller": label, "trajectory": str(args.trajectory), "steps": int(traj.t.shape[0]),
              "model": nominal.path, "site": nominal.site, "nv": nominal.nv, "limits": limits_source,
              "gains": gains_source,
              "initial_offset_m": offset[0], "initial_offset_rad": offset[1], **to_dict(metrics)}
    if real_info is not None:
        result["real_plant"] = real_info
    _warn_beyond_range_torque(result, hint=args.controller == "fdc" and not config.governor_range_torque)
    text = json.dumps(result, indent=2, allow_nan=False)
    if args.out:
        Path(args.out).write_text(text + "\n")
        print(f"wrote {args.out}")
    else:
        print(text)
    if args.trace:
        log_np = {k: np.asarray(v) for k, v in jax.device_get(log)._asdict().items()}
        np.savez(args.trace, t=np.asarray(traj.t), **log_np)
        print(f"wrote {args.trace}")
    if args.plot:
        from fdc_jax.paper.figures import plot_rollout
        plot_rollout(traj, log, limits, args.plot, title=label)
        print(f"wrote {args.plot}")
    if args.animate:
        from fdc_jax.paper.animation import animate_rollout
        animate_rollout(nominal if not args.nric else real, traj, log, limits, args.animate, title=label)
        print(f"wrote {args.animate}")
    return 0
