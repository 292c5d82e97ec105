"""How should derived gains size NRIC's Ka, and does the real plant then stay inside the limits?

    python studies/nric_sizing.py --out studies/results/nric_sizing [--arm MODEL SITE LIMITS ...]

For each arm (by default the UR5e, UR10e, Panda, iiwa14 and Gen3 of `models/`) the derived gains of
`fdc_jax.studies.recommended.recommendation` are judged on the arm's derived real plant
(`fdc_jax.model.real_plant`) through NRIC (eq. 6), on singular crossings of the arm drawn for this script,
at three payloads: none, the derived plant's own and twice it. The gain sets differ only in Ka
(`fdc_jax.control.sizing`):

- "v1 nominal": w_n diag M(home) of the nominal model (rule v1's default for an arm without a real model);
- "real, no bound": w_n diag M(home) of the real plant;
- "v2": the same within the loop bound dt lambda_max(M(q)^-1 Ka) <= 1 (rule v2, the default now),
  from rest (the NRIC integral zero) and from the held start (`fdc_jax.control.nric.held_integral`).

The rule, the derived plant, the bound and the held start are ours, not the paper's. Writes
`results.json` (resumed arm by arm) and prints one row per arm, gain set, start and payload; `--summary`
prints the table of docs/studies.md (question 8) from it.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from pathlib import Path

import numpy as np

ARMS = [(f"models/{n}.xml", "tcp", f"models/{n}_limits.json") for n in ("ur5e", "ur10e", "panda", "iiwa14", "gen3")]
SEED, N_PATHS, DURATION = 20261225, 6, 2.0  # the held-out crossings: drawn for this script only
PAYLOAD_FACTORS = (0.0, 1.0, 2.0)  # x the derived plant's payload mass
N_POSTURES = 2048  # drawn uniformly in the joint ranges for the loop gain (another draw than the rule's)


def judge_arm(model: str, site: str, limits_file: str) -> dict:
    """The gain sets of one arm on its crossings at every payload and start: per-path metrics and the Ka used."""
    import jax
    import mujoco

    from fdc_jax.control.limits import load_limits
    from fdc_jax.control.sizing import loop_gain, plant_inertias
    from fdc_jax.model.home import joint_ranges
    from fdc_jax.model.robot import load_robot
    from fdc_jax.model.real_plant import derive_real_plant
    from fdc_jax.studies.arm_paths import singular_kinds, study_path_set
    from fdc_jax.studies.judge import gains_judge
    from fdc_jax.studies.recommended import recommendation
    from fdc_jax.sim.metrics import within_limits

    nominal = load_robot(model, site=site)
    limits = load_limits(limits_file, nominal.nv)
    real = derive_real_plant(nominal).robot
    m = real.mj_model()
    kg = float(m.body_mass[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "payload")])
    trajs, names = study_path_set(nominal, limits, N_PATHS, SEED, 1, DURATION, kinds=singular_kinds(nominal, SEED))
    out = {"model": model, "site": site, "limits": limits_file, "payload_kg": kg, "paths": names, "runs": {}}
    rec = recommendation(limits, robot=nominal)  # v2: the derived real plant, within the loop bound
    m_home = {k: np.asarray(recommendation(limits, robot=nominal, real=p).derivation["inputs"]["m_nric"])
              for k, p in (("nominal", nominal), ("real", real))}
    w_n = rec.derivation["constants"]["nric_bandwidth"]
    sets = {"v1 nominal": w_n * m_home["nominal"], "real, no bound": w_n * m_home["real"],
            "v2": np.asarray(rec.gains.Ka)}
    out["Ka"] = {k: v.tolist() for k, v in sets.items()}
    lo, hi = joint_ranges(nominal)  # dt lambda_max(M^-1 Ka) on the real plant, with and without its payload
    M = plant_inertias(real, np.random.default_rng(SEED).uniform(lo, hi, (N_POSTURES, nominal.nv)))
    out["loop_gain"] = {k: loop_gain(M, v, rec.config.dt) for k, v in sets.items()}
    out["nric_coupling"] = rec.derivation["inputs"]["nric_coupling"]
    for start in ("rest", "held"):
        f = gains_judge(nominal, dataclasses.replace(rec.config, nric=True, start=start), limits, real)
        for name, ka in sets.items():
            if start == "held" and name != "v2":
                continue
            for factor in PAYLOAD_FACTORS:
                met = jax.device_get(f(rec.gains.replace(Ka=ka), trajs, np.full(len(names), factor * kg)))
                inside = np.asarray(within_limits(met.diverged, met.qd_ratio_max, met.qdd_ratio_max))
                out["runs"][f"{name} {start} x{factor:g}"] = {
                    "inside": inside.tolist(), "diverged": np.asarray(met.diverged).tolist(),
                    "peak": np.maximum(met.qd_ratio_max, met.qdd_ratio_max).tolist(),
                    "time_outside_s": np.asarray(met.time_outside_s).tolist(),
                    "pos_rms_mm": np.asarray(met.pos_err_rms_mm).tolist(),
                    "rot_rms_deg": np.asarray(met.rot_err_rms_deg).tolist()}
    return out


def summary_rows(result: dict) -> list[str]:
    """One line per sizing and payload: paths inside, the worst peak ratio, the median errors."""
    rows = []
    for run, r in result["runs"].items():
        pk = np.asarray(r["peak"], float)
        rows.append(f"{Path(result['model']).stem:8s} {run:22s} inside {sum(r['inside'])}/{len(pk)}"
                    f"  worst peak {np.nanmax(pk):6.2f} ({1e3 * np.nanmax(r['time_outside_s']):6.1f} ms outside)"
                    f"  median pos {np.nanmedian(r['pos_rms_mm']):7.3f} mm"
                    f"  rot {np.nanmedian(r['rot_rms_deg']):6.3f} deg" + ("  DIVERGED" if any(r["diverged"]) else ""))
    return rows


def summary_table(arms: dict) -> str:
    """Markdown: per arm and gain set, the paths inside over the three payloads, the worst peak ratio, the
    longest time outside (a diverged path counts as outside) and the set's loop gain dt lambda_max(M^-1 Ka)."""
    sets = list(dict.fromkeys(k.rsplit(" x", 1)[0] for k in next(iter(arms.values()))["runs"]))
    lines = ["| arm | " + " | ".join(sets) + " |", "|---|" + "---|" * len(sets)]
    for model, a in arms.items():
        cells = []
        for name in sets:
            rs = [r for k, r in a["runs"].items() if k.rsplit(" x", 1)[0] == name]
            inside, n = sum(sum(r["inside"]) for r in rs), sum(len(r["inside"]) for r in rs)
            peak = "diverged" if any(any(r["diverged"]) for r in rs) else \
                f"{max(np.nanmax(np.asarray(r['peak'], float)) for r in rs):.2f}"
            cells.append(f"{inside}/{n}, {peak}, {1e3 * max(max(r['time_outside_s']) for r in rs):.0f} ms, "
                         f"loop {a['loop_gain'][name.rsplit(' ', 1)[0]]:.2f}")
        lines.append(f"| {Path(model).stem} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", required=True, help="results folder")
    p.add_argument("--arm", nargs=3, action="append", metavar=("MODEL", "SITE", "LIMITS"),
                   help="an arm to judge (repeatable; default: the UR5e, UR10e, Panda, iiwa14 and Gen3)")
    p.add_argument("--summary", action="store_true", help="print the table of a finished --out and exit")
    args = p.parse_args(argv)
    if missing := [f for model, _, lim in args.arm or () for f in (model, lim) if not Path(f).is_file()]:
        p.error(f"--arm: no such file {missing[0]}")
    if args.summary:
        print(summary_table(json.loads((Path(args.out) / "results.json").read_text())["arms"]))
        return 0
    import jax
    jax.config.update("jax_enable_x64", True)  # float64, as every validation against the real plant
    from fdc_jax.common.files import ensure_writable_dir, write_json
    from fdc_jax.studies.results import device_label, git_commit
    out = ensure_writable_dir(args.out, "--out")
    done = out / "results.json"
    from fdc_jax.control.sizing import RULE
    old = json.loads(done.read_text()) if done.is_file() else {}
    results = old["arms"] if old.get("rule") == RULE else {}  # resumes arm by arm, rows of this rule only
    for model, site, lim in args.arm or ARMS:
        if model in results:
            continue
        t0 = time.perf_counter()
        results[model] = judge_arm(model, site, lim) | {"seconds": round(time.perf_counter() - t0, 1)}
        write_json(done, {"arms": results, "seed": SEED, "duration_s": DURATION, "commit": git_commit(),
                          "rule": RULE, "device": device_label(), "dtype": "float64"})
        print("\n".join(summary_rows(results[model])), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
