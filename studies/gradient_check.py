"""Does the gradient the tuner follows predict how its judged objective changes? AD against finite differences.

    python studies/gradient_check.py [--config studies/configs/compare_tuners_nric.toml] [--paths 8]
                                     [--out studies/results/gradient_check] [--resume]

On the first `--paths` training paths of a `compare_tuners.py` config, at each gain set of `POINTS`,
the judged slope of each path's objective (central differences) against the forward-mode slope
through each of `VARIANTS` (`--variants`, default all): `fdc_jax.studies.gradient_check` says what
each is. Writes DIR/slopes.csv (one row per point, path and parameter), DIR/summary.md (per
variant: sign agreement with the h = 0.1 difference, its correlation, the median relative error)
and DIR/meta.json, with the device and wall time. The judged values and each variant's slopes are
recorded in DIR/stages/ as they end; `--resume` after a kill keeps them.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from fdc_jax.studies.compare_config import load_config
from fdc_jax.studies.gradient_check import VARIANTS, shown, slopes, summarize


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default=str(Path(__file__).parent / "configs" / "compare_tuners_nric.toml"))
    ap.add_argument("--paths", type=int, default=8)
    ap.add_argument("--out", default="studies/results/gradient_check")
    ap.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=list(VARIANTS), metavar="NAME",
                    help=f"which AD slopes to compute, of: {'; '.join(VARIANTS)}")
    ap.add_argument("--resume", action="store_true", help="after a kill: keep what --out/stages/ recorded")
    args = ap.parse_args(argv)
    try:
        cfg = load_config(Path(args.config))
    except ValueError as e:
        ap.error(str(e))
    from fdc_jax.common.devices import set_cpu_devices
    set_cpu_devices()
    import jax
    jax.config.update("jax_enable_x64", True)
    from fdc_jax.common.files import markdown_table
    from fdc_jax.studies.results import device_label

    from fdc_jax.studies.stages import Stages

    t_start = time.perf_counter()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    stages = Stages(out, {"config": cfg, "paths": args.paths}, args.resume)  # the judged values, each variant
    df, pick, refs, scale = slopes(cfg, args.paths, args.variants, stages)
    df.to_csv(out / "slopes.csv", index=False)
    s = summarize(df, args.variants)
    meta = {"config": shown(args.config), "paths": pick.tolist(), "scale": scale, "device": device_label(),
            "wall_s": round(time.perf_counter() - t_start, 1), "refs": [float(x) for x in refs]}
    (out / "summary.md").write_text(
        "# AD slopes against finite differences of the judged objective\n\n"
        f"`python studies/gradient_check.py --config {shown(args.config)} --paths {args.paths} --variants "
        + " ".join(f"'{v}'" for v in dict.fromkeys(args.variants)) + f"`; "
        f"{meta['device']}; {meta['wall_s']} s.\n\n" + markdown_table(s) + "\n")
    (out / "meta.json").write_text(json.dumps(meta, indent=1))
    print(markdown_table(s))
    print(json.dumps(meta))


if __name__ == "__main__":
    main()
