"""Gain sets judged on held-out singular crossings at scale: real plant, NRIC, random payloads.

    python studies/holdout.py [--config studies/configs/holdout.toml] [--out DIR] [--resume]

For each limit scale and each [[candidate]] of the config (or pick of a `compare_tuners.py`
picks.json), every held-out crossing is rolled out on the real plant through NRIC with a random
payload and judged against s x eq. (24): `fdc_jax.studies.holdout` describes the config and the
rows. Writes DIR/rows.csv (appended candidate by candidate: --resume after a kill repeats or loses
no row), DIR/results.csv and DIR/results.md (`fdc_jax.studies.holdout_summary`), DIR/meta.json.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from fdc_jax.studies.holdout import judge_candidate, load_config
from fdc_jax.studies.holdout_summary import summarize


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default=str(Path(__file__).parent / "configs" / "holdout.toml"))
    ap.add_argument("--out", default="out/holdout")
    ap.add_argument("--resume", action="store_true", help="keep the rows of candidates already judged")
    args = ap.parse_args(argv)
    try:
        cfg = load_config(Path(args.config))
    except ValueError as e:
        ap.error(str(e))
    from fdc_jax.common.devices import set_cpu_devices
    set_cpu_devices()  # one XLA device per core; the paths are split over them
    import jax
    jax.config.update("jax_enable_x64", True)
    import jax.numpy as jnp
    import pandas as pd

    from fdc_jax.common.files import atomic_write_bytes, markdown_table
    from fdc_jax.model.robot import load_robot
    from fdc_jax.sim.trajectories import nonsingular
    from fdc_jax.studies.path_sets import holdout_paths
    from fdc_jax.studies.results import device_label

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows_path = out / "rows.csv"
    done = pd.read_csv(rows_path) if (args.resume and rows_path.exists()) else None
    if done is None and rows_path.exists():
        rows_path.unlink()
    t0 = time.perf_counter()
    nominal = load_robot()
    real = load_robot("models/indy7_real.xml") if cfg["nric"] else None
    held, kinds, payloads = holdout_paths(cfg["seed"], cfg["per_kind"], cfg["duration"], cfg["payload_kg"])
    ns = jax.tree_util.tree_map(lambda x: jnp.asarray(x)[None], nonsingular(duration=cfg.get("nonsingular_duration", 6.0)))
    chunk = int(cfg.get("chunk", 64))
    print(f"{len(kinds)} held-out paths x {int(held.t.shape[1])} samples, {len(cfg['candidate'])} candidates x "
          f"{len(cfg['scales'])} scales, on {device_label()}", flush=True)
    for cand in cfg["candidate"]:
        for scale in cfg["scales"]:
            if done is not None and ((done.candidate == cand["name"]) & (done.scale == scale)).any():
                continue
            if "scales" in cand and scale not in cand["scales"]:  # a pick tuned for another scale
                continue
            df = judge_candidate(nominal, real, cand, scale, held, kinds, payloads, ns, cfg["nric"], chunk)
            done = df if done is None else pd.concat([done, df], ignore_index=True)
            atomic_write_bytes(rows_path, lambda fh, d=done: fh.write(d.to_csv(index=False).encode()))  # one candidate x scale at a time
    s = summarize(done, cfg["candidate"][0]["name"])
    s.to_csv(out / "results.csv", index=False)
    (out / "results.md").write_text(markdown_table(s))
    meta = {"config": cfg, "device": device_label(), "wall_s": round(time.perf_counter() - t0, 1),
            "samples_per_path": int(held.t.shape[1]), "paths_per_kind": cfg["per_kind"]}
    (out / "meta.json").write_text(json.dumps(meta, indent=2) + "\n")
    print(s.to_string(index=False))
    print(f"wrote {out}/rows.csv, results.csv, results.md, meta.json in {meta['wall_s']} s")


if __name__ == "__main__":
    sys.exit(main())
