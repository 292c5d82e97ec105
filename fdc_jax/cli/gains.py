"""`fdc-jax gains`: the recommended gains for an arm and its limits, checked on held-out paths, as JSON.

Without --model and --limits: the paper's gains (the Indy7 at eq. (24), the paper's setting); the
Indy7 with --limits: the same with the governor. Any other arm: gains derived for that arm and limits
by OUR sizing rule (`fdc_jax.control.sizing`), with
the clip governor, and a short check on held-out paths of the arm (`fdc_jax.studies.sizing_check`);
the JSON records the rule, its inputs, the model's hash, the limits and the check. By default (not with
--no-refine) a short study first refines the rule's a, b0, f_cut on the arm's own paths
(`fdc_jax.studies.sizing_refine`, other paths than the check's) and keeps its pick.
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

from fdc_jax.cli.arm import load_arm

REFINE_DEFAULT = True  # derived gains are refined unless --no-refine (why: docs/studies.md, question 8)
GAINS_CACHE_ENV = "FDC_JAX_GAINS_CACHE"  # where refinements are kept (default ~/.cache/fdc_jax/gains)


def _cache_file(derivation: dict) -> Path:
    """The refinement's cache file for one derivation (the rule, its inputs, the model's hash, the limits),
    the NRIC plant left out: the refinement runs on the nominal plant, which the NRIC gains do not touch."""
    import hashlib
    import json
    import os
    from fdc_jax.control.sizing import NRIC_INPUTS
    nominal = {k: v for k, v in derivation.items() if k != "nric_plant"}
    nominal["inputs"] = {k: v for k, v in derivation["inputs"].items() if k not in NRIC_INPUTS}
    key = hashlib.sha256(json.dumps(nominal, sort_keys=True, default=str).encode()).hexdigest()[:20]
    root = Path(os.environ.get(GAINS_CACHE_ENV) or Path.home() / ".cache" / "fdc_jax" / "gains")
    return root / f"refined-{key}.json"


def cached_refinement(robot, rec):
    """The refinement of `rec`'s derived gains on the arm's own paths (`fdc_jax.studies.sizing_refine`),
    computed once per derivation and kept in the gains cache, so that `fdc-jax simulate` without --gains
    runs the pick `fdc-jax gains` made. Returns the refinement's record, or None where no set was feasible."""
    import json

    from fdc_jax.studies.sizing_refine import refine
    path = _cache_file(rec.derivation)
    try:
        return json.loads(path.read_text())["refined"]
    except (OSError, ValueError, KeyError):
        pass
    result = refine(robot, rec.gains, rec.limits, rec.config)
    try:
        from fdc_jax.common.files import write_json
        path.parent.mkdir(parents=True, exist_ok=True)
        write_json(path, {"refined": result})
    except (OSError, TypeError, ValueError):
        pass  # the cache only saves time
    return result


def derives(args, limits_source: str) -> bool:
    """Whether the options ask for derived gains (another arm or other limits than the paper's setting)."""
    return getattr(args, "model", None) is not None or limits_source not in ("", "eq. (24)")


def _fmt(x) -> str:
    import numpy as np
    return np.array2string(np.asarray(x, dtype=float), precision=4, separator=", ")


def _mm(x) -> str:
    return "diverged" if x is None else f"{x:.3g} mm"


def _ratio(derived, constants) -> float:
    """Geometric-mean error of the derived gains over the Indy7's constants' (None: diverged): inf where only
    the derived diverged, 0 where only the constants did, nan where both did."""
    if derived is None or constants is None:
        return float("nan") if derived is None and constants is None else float("inf") if derived is None else 0.0
    return derived / constants


def run_gains(args) -> int:
    """Run `fdc-jax gains`; print what it ran to stderr and the JSON to --out or stdout.

    Returns:
      The exit code, 0.

    Raises:
      ValueError: for bad input (one stderr line, exit code 2, from `main`).
    """
    from fdc_jax.common.files import check_parent_writable
    from fdc_jax.studies.gains_file import gains_to_json
    from fdc_jax.studies.recommended import recommendation
    check_parent_writable(args.out, f"--out {args.out}")
    t0 = time.perf_counter()
    arm = load_arm(args)
    if not derives(args, arm.limits_source):
        rec = recommendation(None, robot=arm.nominal)
        text = gains_to_json(rec.gains)
        print("the paper's gains (eqs. 23-25, f_cut = 300 N): the Indy7 at eq. (24), the paper's setting; "
              "give --model or --limits for gains derived for an arm and its limits", file=sys.stderr)
    else:
        text = _derived(args, arm, t0)
    if args.out:
        Path(args.out).write_text(text)
        print(f"wrote {args.out}")
    else:
        print(text)
    return 0


def _derived(args, arm, t0) -> str:
    from fdc_jax.control.gains import paper
    from fdc_jax.studies.gains_file import gains_to_json
    from fdc_jax.studies.recommended import recommendation
    from fdc_jax.studies.sizing_check import check_gains, check_paths
    from fdc_jax.cli.arm import real_plant
    robot, limits = arm.nominal, arm.limits
    real, real_info = real_plant(args, robot)  # the plant NRIC drives sizes Ka: --real-model, else derived
    rec = recommendation(limits, robot=robot, real=real)
    err = sys.stderr
    print(f"{rec.note}", file=err)
    ctrl = (f"  controller: {rec.controller['mode']}, saturation {rec.config.saturation}, governor "
            f"{rec.config.governor}, margin {rec.config.margin} (in the file's 'controller', which simulate --gains "
            f"applies)")
    if rec.derivation is None:  # the Indy7: the paper's gains with the governor
        print(ctrl, file=err)
        return gains_to_json(rec.gains, controller=rec.controller)
    g, inp = rec.gains, rec.derivation["inputs"]
    print(f"arm {robot.path} (site {robot.site}, {robot.nv} joints), limits {arm.limits_source}", file=err)
    print(f"  inputs: typical Lambda (position, orientation) {_fmt(inp['lambda_typical'])}, diag Lambda(home) "
          f"{_fmt(inp['lambda_home'])}, diag M(home) {_fmt(inp['m_home'])}, "
          f"|J| quantiles {_fmt(inp['measure_quantiles'])} at {inp['quantiles']}", file=err)
    print(f"  NRIC sized to the plant it drives ({real_info['source']}): diag M(home) {_fmt(inp['m_nric'])}; "
          f"--real-model sizes it to yours", file=err)
    print(f"  gains: K {_fmt(g.K)}, D {_fmt(g.D)}, a {float(g.a):.4g}, b0 {float(g.b0):.4g}, "
          f"f_cut {float(g.f_cut):.4g}, Ka {_fmt(g.Ka)}, Kp {float(g.Kp[0]):.4g}, Ki {float(g.Ki[0]):.4g}", file=err)
    print(ctrl, file=err)
    deriv = dict(rec.derivation, limits_source=arm.limits_source)
    from fdc_jax.control.sizing import sizing_from_dict
    refined = None
    # a short study on the arm's own paths (not the check's), unless --no-refine
    if REFINE_DEFAULT if getattr(args, "refine", None) is None else args.refine:
        from fdc_jax.studies.sizing_check import scaled_gains
        refined = cached_refinement(robot, rec)
        if refined is None:
            print("  refinement: no set around the rule kept every path inside the limits; the rule's gains kept",
                  file=err)
        else:
            print(f"  refined on {len(refined['paths'])} paths of the arm (arm_families, seed "
                  f"{refined['paths_info']['seed']}), {refined['feasible']} of {refined['sets']} sets feasible: "
                  f"{refined['pick']} ({refined['gm_err_mm']:.3g} mm, the rule's {_mm(refined['rule_gm_err_mm'])}); "
                  f"--no-refine keeps the rule's", file=err)
            g = scaled_gains(g, refined["factors"])
            print(f"  refined gains: a {float(g.a):.4g}, b0 {float(g.b0):.4g}, f_cut {float(g.f_cut):.4g}", file=err)
    if getattr(args, "no_check", False):
        print("  no check on held-out paths (--no-check)", file=err)
        if refined is not None:
            deriv["refined"] = refined
        return gains_to_json(g, controller=rec.controller, derivation=deriv)
    paths = check_paths(robot, sizing_from_dict(inp))
    sets = {"derived": g, "indy7_constants": paper(nv=robot.nv)}  # the paper's gains with the governor
    res = check_gains(robot, paths, limits, sets, rec.config)
    for name, r in res.items():
        rows = "; ".join(f"{p}: {v['err_mean_mm']:.3g} mm mean, peak {v['peak_ratio']:.2f} x limits"
                         + (", DIVERGED" if v["diverged"] else "") for p, v in r["paths"].items())
        gm = "diverged" if r["gm_err_mm"] is None else f"{r['gm_err_mm']:.3g} mm"
        print(f"  check, {name}: geometric mean {gm} ({rows})", file=err)
    ratio = _ratio(res["derived"]["gm_err_mm"], res["indy7_constants"]["gm_err_mm"])
    print(f"  check: derived / indy7_constants = {ratio:.3g}" + (
        " (the Indy7's constants track these paths better: `fdc-jax study` searches this arm's gains further)"
        if ratio > 1 else ""), file=err)
    check = {"paths": list(paths.names), "paths_info": paths.info, "controller": rec.controller,
             "results": res, "derived_over_indy7_constants": ratio if math.isfinite(ratio) else None,
             "seconds": round(time.perf_counter() - t0, 1),
             "note": "held-out paths of the arm built from its model (fdc_jax.studies.sizing_check), not used by "
                     "the rule; indy7_constants: the paper's gains of eq. (23)-(25) with the same governor"}
    print(f"  ({check['seconds']} s)", file=err)
    if refined is not None:
        deriv["refined"] = refined  # `rederive` applies the pick's factors
    return gains_to_json(g, controller=rec.controller, derivation=deriv, check=check)
