#!/usr/bin/env bash
# The frontier sweeps on one GPU, from copies of studies/configs/NAME.toml with study.dtype,
# study.backend and sweep.vector_width set on the command line. Run from the repository root:
#   bash benchmarks/gpu/frontier.sh DTYPE BACKEND WIDTH BUDGET_S     results: $OUT/frontier.tgz, $OUT/*_summary.csv
# e.g. bash benchmarks/gpu/frontier.sh float64 chain 8192 540. NAMES selects the configs (default:
# frontier_10k frontier_10k_constraint); a sweep is skipped when less than 60 s of BUDGET_S are left.
# HEAD_ROWS=N also writes the sweep's first N rows to $OUT/NAME_head.parquet (for the CPU check:
# benchmarks/frontier_precision.py --gpu-rows). CLEAR_PATHS="2 3" empties the sweep's path cache
# ($FDC_JAX_CACHE_DIR/fdc_paths, fdc_jax.studies.path_cache) before the 2nd and 3rd sweep: a warm
# compilation cache with the paths built. CODES="DIR1 DIR2 ..." runs the i-th sweep with the package in
# DIR_i (default: this checkout), e.g. an earlier commit's `git archive REV fdc_jax models | tar -x -C DIR`,
# for a baseline on the same card. SCALAR=1 adds sweep.scalar = true (the step traced entry by entry).
set -uo pipefail
S=$(date +%s); DT=$1; BE=$2; W=$3; END=$((S + $4))
OUT=${OUT:-/tmp/out}; R=/tmp/fr_$S; mkdir -p "$OUT" "$R"
# Without MuJoCo on the machine, the wheels in $WHL_DIR go to /tmp/site, as in phase1.sh (which may
# have installed them there already).
WHL_DIR=${WHL_DIR:-.whl}
if ! python3 -c "import mujoco, mujoco.mjx" 2>/dev/null; then
  ls /tmp/site/mujoco >/dev/null 2>&1 || python3 -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --upgrade --target /tmp/site $WHL_DIR/*.whl || exit 1
fi
export PYTHONPATH=/tmp/site:$PWD PYTHONUNBUFFERED=1 FDC_JAX_CACHE_DIR=/tmp/fdc_cache
nvidia-smi -L | tee $R/machine.txt
i=0; codes=(${CODES:-})
for name in ${NAMES:-frontier_10k frontier_10k_constraint}; do
  i=$((i + 1))
  case " ${CLEAR_PATHS:-} " in *" $i "*) rm -rf "$FDC_JAX_CACHE_DIR/fdc_paths"; echo "run $i: path cache emptied";; esac
  cfg=$R/${name}_gpu.toml
  sed -e "s/^dtype = .*/dtype = \"$DT\"/" -e "s/^backend = .*/backend = \"$BE\"/" \
      -e "s/^vector_width = .*/vector_width = $W${SCALAR:+\\nscalar = true}/" studies/configs/$name.toml > $cfg
  grep -n "^dtype\|^backend\|^vector_width\|^scalar\|^saturation\|^n = \|^duration\|^random" $cfg | tee -a $R/$name.txt
  left=$((END - $(date +%s)))
  [ $left -lt 60 ] && { echo "$name: skipped, $left s left" | tee -a $R/$name.txt; continue; }
  t0=$(date +%s.%N); code=${codes[$((i - 1))]:-$PWD}
  echo "$name: run $i, code $code, start $(date -u +%T), limit $left s" | tee -a $R/$name.txt
  PYTHONPATH=/tmp/site:$code timeout $left python3 -P -m fdc_jax.cli sweep $cfg --out /tmp/$name --overwrite --no-progress 2>&1 | grep --line-buffered -v "Failed to import" | tee -a $R/$name.txt
  echo "$name: exit ${PIPESTATUS[0]}, wall $(awk -v a=$t0 -v b=$(date +%s.%N) 'BEGIN{printf "%.1f", b-a}') s (process start to exit)" | tee -a $R/$name.txt
  cp /tmp/$name/manifest.json $R/${name}_${i}_manifest.json 2>/dev/null
  python3 - $name $OUT <<'PYEOF' 2>&1 | grep -v "Failed to import" | tee -a $R/$name.txt
import json, sys, pandas as pd
from fdc_jax.studies.sweep import summarize
name, out = sys.argv[1], sys.argv[2]
m = json.load(open(f"/tmp/{name}/manifest.json"))
print({k: m.get(k) for k in ("n_rows", "n_gain_sets", "n_trajectories", "samples_per_trajectory", "batch_rows",
                             "vector_width", "device", "complete")})
print("last_run", m.get("last_run"))
df = pd.read_parquet(f"/tmp/{name}/results.parquet")
s = summarize(df)
s.to_csv(f"{out}/{name}_summary.csv", index=False)
import os
if int(os.environ.get("HEAD_ROWS", 0)):
    df.head(int(os.environ["HEAD_ROWS"])).to_parquet(f"{out}/{name}_head.parquet")
rows_hash = int(pd.util.hash_pandas_object(df, index=False).sum()) % 2**64  # equal rows, equal hash (runs compared)
print(f"results.parquet rows {len(df)}, diverged {int(df.diverged.sum())}, rows hash {rows_hash:016x}; "
      f"summary {s.shape} -> {name}_summary.csv")
PYEOF
done
tar czf $OUT/frontier.tgz -C /tmp fr_$S
ls -la $OUT
