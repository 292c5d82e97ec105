"""`studies/holdout.py`: gain sets judged on held-out singular crossings at scale: real plant, NRIC, random payloads.
For each limit scale s (qd_max and qddot_max of eq. (24) times s) and each entry of the config's
[[candidate]] list (gains, saturation, governor, margin, jerk_time), every held-out crossing of the random
singular family (`fdc_jax.sim.trajectories.random_singular`, `per_kind` per singularity type, seeds
the tuners never saw) is rolled out on the real plant (models/indy7_real.xml) driven through NRIC
(eq. 6), with a payload drawn uniformly from `payload_kg` per path, and judged against s x eq. (24)
(`fdc_jax.sim.metrics.within_limits`); the Fig. 7 non-singular path is judged beside them.
A diverged rollout counts as outside and its error is left out of the means (and counted).

Writes DIR/rows.csv (one row per candidate, scale and path; appended candidate by candidate, so a
killed run resumes with --resume without repeating or losing rows), DIR/results.csv and
DIR/results.md (per candidate and scale: fraction inside and mean RMS position error per type and
payload band, the non-singular error and its ratio to the paper's gains, and how much the
acceleration governor acted: the fraction of paths where it acted at all and its mean time per
path, `fdc_jax.sim.metrics.Metrics.governed_time_s`), DIR/meta.json. A
candidate's `scales` restricts it to those limit scales; `picks = "picks.json"` adds the picks of a
`compare_tuners.py` run, each at the scale it was tuned for (a list of files adds the picks of
several runs; a pick two runs share, same name, scale and gains, is judged once). A candidate's `start = "held"` starts
the real plant holding q0 under its payload (`fdc_jax.control.nric.held_integral`) instead of
released from rest.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from fdc_jax.common.files import read_toml

METRICS = ("pos_err_rms_mm", "rot_err_rms_deg", "qd_ratio_max", "qdd_ratio_max", "governed_time_s")  # kept per row
CANDIDATE_KEYS = {"name", "mode", "saturation", "governor", "margin", "jerk_time", "start", "f_cut", "b0", "a",
                  "k_scale", "scales"}
PICK_CONTROLLER = ("saturation", "governor", "margin")  # what a compare_tuners pick was tuned under


def picks_candidates(path: Path) -> list[dict]:
    """Candidates from a `compare_tuners.py` picks.json: each method's pick at its own limit scale only,
    under the controller it was tuned with (the config's saturation, governor and margin)."""
    meta = json.loads(Path(path).read_text())
    ctl = {k: meta["config"][k] for k in PICK_CONTROLLER if k in meta["config"]}
    return [{"name": name, **ctl, **{k: float(v) for k, v in gains.items()}, "scales": [float(scale)]}
            for scale, methods in meta["picks"].items() for name, gains in methods.items()]


def load_config(path: Path) -> dict:
    """The config, with `picks = "PICKS.json"` or a list of them (relative to the config) added as candidates."""
    path = Path(path)
    cfg = read_toml(path, "holdout config")
    files = cfg.get("picks", [])
    for f in [files] if isinstance(files, str) else files:
        picks = path.parent / f
        if not picks.is_file():
            raise ValueError(f"holdout config {path}: picks file not found: {picks}")
        for c in picks_candidates(picks):
            same = [d for d in cfg.get("candidate", []) if d["name"] == c["name"] and d.get("scales") == c["scales"]]
            if same and same[0] != c:
                raise ValueError(f"holdout config {path}: pick {c['name']!r} at scale {c['scales'][0]} differs "
                                 f"between picks files (rename one method)")
            if not same:
                cfg["candidate"] = cfg.get("candidate", []) + [c]
    need = {"seed", "duration", "per_kind", "payload_kg", "scales", "nric", "candidate"}
    missing = need - set(cfg)
    if missing:
        raise ValueError(f"holdout config {path}: missing keys {sorted(missing)}")
    for c in cfg["candidate"]:
        unknown = set(c) - CANDIDATE_KEYS
        if unknown or "name" not in c:
            raise ValueError(f"holdout config {path}: candidate {c.get('name')!r} has unknown keys {sorted(unknown)}"
                             " or no name")
    return cfg


def judge_candidate(nominal, real, cand: dict, scale: float, held, kinds, payloads, ns, nric: bool, chunk: int):
    """One row per held-out path and the Fig. 7 path `ns` (kind "nonsingular", path -1, 1 kg) for candidate
    `cand` at limit scale `scale`: METRICS, diverged and inside (`within_limits` against scale x eq. (24)).
    The paths are judged `chunk` at a time, with a progress bar on stderr."""
    import jax
    import jax.numpy as jnp
    import pandas as pd
    from tqdm import tqdm
    from fdc_jax.control.config import mode
    from fdc_jax.control.gains import paper
    from fdc_jax.control.limits import paper_limits
    from fdc_jax.sim.metrics import within_limits
    from fdc_jax.studies.judge import gains_judge
    limits = paper_limits().scaled(scale)
    config = mode(cand.get("mode", "JD+CFS"), nric=nric, governor=cand.get("governor", "none"),
                  margin=cand.get("margin", 0.95), start=cand.get("start", "rest"),
                  **({"jerk_time": cand["jerk_time"]} if "jerk_time" in cand else {}),
                  **({"saturation": cand["saturation"]} if "saturation" in cand else {}))
    base = paper()
    ks = cand.get("k_scale", 1.0)
    gains = base.replace(f_cut=cand.get("f_cut", 300.0), b0=cand.get("b0", 50.0), a=cand.get("a", 0.04),
                         K=base.K * ks, D=base.D * ks)

    f = gains_judge(nominal, config, limits, real, gains=gains)  # the gains compiled in, as ever

    def record(m, j, kind, path, kg, name=cand["name"], scale=scale):
        """One row: member j of the metrics m."""
        return {"candidate": name, "scale": scale, "kind": kind, "path": path, "payload_kg": kg,
                **{k: float(np.asarray(getattr(m, k))[j]) for k in METRICS},
                "diverged": bool(np.asarray(m.diverged)[j])}

    recs = []
    bar = tqdm(total=len(kinds) + 1, desc=f"{cand['name']} s={scale}", unit="path", file=sys.stderr)
    for i in range(0, len(kinds), chunk):
        sl = slice(i, min(i + chunk, len(kinds)))
        m = jax.device_get(f(jax.tree_util.tree_map(lambda x: x[sl], held), jnp.asarray(payloads[sl])))
        recs += [record(m, j, kinds[i + j], i + j, float(payloads[i + j])) for j in range(sl.stop - sl.start)]
        bar.update(sl.stop - sl.start)
    m = jax.device_get(f(ns, jnp.asarray([1.0])))
    recs.append(record(m, 0, "nonsingular", -1, 1.0))
    bar.update(1)
    bar.close()
    df = pd.DataFrame(recs)
    df["inside"] = np.asarray(within_limits(df.diverged.to_numpy(), df.qd_ratio_max.to_numpy(),
                                            df.qdd_ratio_max.to_numpy()))
    return df
