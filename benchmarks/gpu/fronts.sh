#!/usr/bin/env bash
# The front comparison at GPU size (studies/configs/compare_fronts_gpu.toml) and the price of a batched
# gradient step on the card (benchmarks/bench_front_step.py). Run from the repository root:
#   bash benchmarks/gpu/fronts.sh [--set KEY=VALUE ...]
# The items go to studies/compare_fronts.py. Results under $OUT (default /tmp/out): compare_fronts_gpu/
# (results.json, curves.csv, summaries, fronts.png), compare_fronts.log, front_step.log. STEP_ARGS: the
# options of bench_front_step.py (default "--batch 32 --wide 1024 --paths 8 --repeats 3"; "none" skips it),
# run after the comparison so that it finds the comparison's programs in the compilation cache.
# LIMIT_S bounds each part (default 560 s). Wheels in $WHL_DIR (default .whl) go to /tmp/site when
# MuJoCo or Optuna is missing (benchmarks/gpu/README.md).
set -uo pipefail
OUT=${OUT:-/tmp/out}; mkdir -p "$OUT"; LIMIT_S=${LIMIT_S:-560}; WHL_DIR=${WHL_DIR:-.whl}
if ! python3 -c "import mujoco.mjx, optuna, pymoo" 2>/dev/null; then
  python3 -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --upgrade --target /tmp/site $WHL_DIR/*.whl || exit 1
fi
export PYTHONPATH=/tmp/site:$PWD PYTHONUNBUFFERED=1 FDC_JAX_CACHE_DIR=${FDC_JAX_CACHE_DIR:-/tmp/fdc_cache}
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader | tee "$OUT/machine.txt"
S=$(date +%s)
timeout $LIMIT_S python3 -P studies/compare_fronts.py studies/configs/compare_fronts_gpu.toml \
  --out "$OUT/compare_fronts_gpu" "$@" 2>&1 | grep --line-buffered -v "Warning\|optuna_warn\|Failed to import" \
  | tee "$OUT/compare_fronts.log"
echo "compare_fronts: exit ${PIPESTATUS[0]}, $(( $(date +%s) - S )) s" | tee -a "$OUT/compare_fronts.log"
STEP_ARGS=${STEP_ARGS:-"--batch 32 --wide 1024 --paths 8 --repeats 3"}
if [ "$STEP_ARGS" != none ]; then
  timeout $LIMIT_S python3 -P benchmarks/bench_front_step.py $STEP_ARGS 2>&1 | grep -v "Failed to import" \
    | tee "$OUT/front_step.log"
fi
