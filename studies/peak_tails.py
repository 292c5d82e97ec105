"""How far the held-out paths' peak joint rates lie beyond the training paths': the tails of a study.

    python studies/peak_tails.py --config studies/configs/compare_tuners_nric_payload.toml \
        --picks studies/results/compare_tuners_nric_payload/picks.json [--picks LABEL=PATH ...] \
        [--kinds wrist|none] [--out studies/results/peak_tails] [--resume]

For every gain set in the given `compare_tuners.py` picks files (each method's pick, at each scale
of the config, named "LABEL METHOD"; a set met twice is judged once), on the config's training
paths and on its held-out crossings of `--kinds` (the same paths and payloads as the study:
`fdc_jax.studies.path_sets.study_paths`), under the study's own controller
(`fdc_jax.studies.judge.Evaluator`): the
quantiles (50, 90, 95, 99, 100 %) over the paths of each path's peak ratio
r = max(r_qd, r_qdd) against s x eq. (24), its tail means CVaR_0.1 and CVaR_0.5 (the mean of the
worst 10 % and 50 % of the paths: the tail term of the objective, `fdc_jax.sim.metrics.cvar`), and the fraction of paths with r > 1 and with
r > 1 - train_margin (0.97 unless the config sets one). A tuner's objective sees only the training
tail; where the held-out tail runs further, a pick that the training paths keep inside leaves the
limits on paths it never saw, and a margin in the objective must cover the gap.

Writes DIR/peak_tails.csv and DIR/peak_tails.md, with the device and wall time. The helpers and the judging
are `fdc_jax.studies.peak_tails`'s; each path set's ratios are recorded in DIR/stages/ as it ends, and
`--resume` after a kill keeps them.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from fdc_jax.studies.compare_config import load_config
from fdc_jax.studies.judge import Judge as Evaluator
from fdc_jax.studies.path_sets import HOLDOUT_KINDS, study_paths
from fdc_jax.studies.peak_tails import gain_sets, judged_tails


def picks_arg(text: str) -> tuple[str, Path]:
    """--picks [LABEL=]PATH -> (LABEL or "", PATH)."""
    label, _, path = text.rpartition("=")
    return label, Path(path)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", required=True)
    ap.add_argument("--picks", action="append", required=True, type=picks_arg, metavar="[LABEL=]PATH",
                    help="a compare_tuners picks.json, its picks named 'LABEL METHOD' (repeatable)")
    ap.add_argument("--kinds", default="wrist",
                    help=f"comma-separated held-out kinds, of {list(HOLDOUT_KINDS)}, or 'none': the training paths only")
    ap.add_argument("--out", default="out/peak_tails")
    ap.add_argument("--resume", action="store_true", help="after a kill: keep the path sets --out/stages/ recorded")
    args = ap.parse_args(argv)
    training_only = args.kinds.strip() == "none"
    kinds = () if training_only else tuple(k.strip() for k in args.kinds.split(",") if k.strip())
    if (not kinds and not training_only) or set(kinds) - set(HOLDOUT_KINDS):
        ap.error(f"--kinds must name some of {list(HOLDOUT_KINDS)}, got {args.kinds!r}")
    try:
        cfg = load_config(Path(args.config))
    except ValueError as e:
        ap.error(str(e))
    missing = [str(p) for _, p in args.picks if not p.is_file()]
    if missing:
        ap.error(f"--picks: no such file {missing[0]}")
    sets = gain_sets(args.picks)
    from fdc_jax.common.devices import set_cpu_devices
    set_cpu_devices()
    import jax
    jax.config.update("jax_enable_x64", True)
    import pandas as pd
    from fdc_jax.common.files import markdown_table
    from fdc_jax.control.config import mode
    from fdc_jax.control.limits import paper_limits
    from fdc_jax.model.real_plant import real_plant_for
    from fdc_jax.model.robot import load_robot
    from fdc_jax.studies.results import device_label
    from fdc_jax.studies.stages import Stages
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    stages = Stages(out, {"config": cfg, "sets": sets, "kinds": kinds}, args.resume)  # one per scale and path set
    t0 = time.perf_counter()
    nominal = load_robot()
    real = real_plant_for(nominal)[0] if cfg.get("nric") else None
    paths = study_paths(cfg, kinds=kinds, nonsingular_holdout=False)
    sets_of = {"training": paths["train"], **{f"held-out {k}": p for k, p in paths["holdout"].items()}}
    threshold = 1.0 - cfg.get("train_margin", 0.03)
    lim, rows = paper_limits(), []
    for scale in cfg["scales"]:
        named = sets.get(str(scale), {})
        if not named:
            continue
        config = mode("JD+CFS", saturation=cfg.get("saturation", "constraint_smooth"), nric=real is not None,
                      governor=cfg.get("governor", "none"), margin=cfg["margin"])
        ev = Evaluator(nominal, config, lim.scaled(scale), real)
        rows += judged_tails(ev, named, sets_of, scale, threshold, stages)
    if not rows:
        ap.error("no pick of the --picks files is at a scale of the config")
    df = pd.DataFrame(rows)
    df.to_csv(out / "peak_tails.csv", index=False)
    wall = time.perf_counter() - t0
    (out / "peak_tails.md").write_text(
        f"Peak ratio max(r_qd, r_qdd) per path against s x eq. (24): quantiles over the paths, and the fraction "
        f"above 1 and above {threshold:g} (config {args.config}; {device_label()}, {wall:.0f} s)\n\n"
        + markdown_table(df, digits=4))
    print(df.round(4).to_string(index=False))
    print(f"wrote {out}/peak_tails.csv, peak_tails.md in {wall:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
