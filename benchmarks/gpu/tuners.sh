#!/usr/bin/env bash
# studies/compare_tuners.py on one GPU, once per tuner seed, within a deadline. From the repository root:
#   bash benchmarks/gpu/tuners.sh CONFIG BUDGET_S SEED...      results: $OUT/seedN/ (the study's files), $OUT/tuners.log
# e.g. bash benchmarks/gpu/tuners.sh studies/configs/compare_tuners_nric_payload_fresh.toml 540 1 2 3
# METHODS (default sobol,optuna_tpe,optuna_cmaes,gradient) picks the tuners. A seed whose study
# folder was carried in $RESUME_DIR/seedN (a run cut off by the deadline: its stages/ and the
# gradient checkpoint) continues with --resume; a seed with less than 60 s left is skipped.
set -uo pipefail
S=$(date +%s); CFG=$1; END=$((S + $2)); shift 2
OUT=${OUT:-/tmp/out}; mkdir -p "$OUT"; LOG=$OUT/tuners.log
WHL_DIR=${WHL_DIR:-.whl}
if ! python3 -c "import mujoco, mujoco.mjx, optuna" 2>/dev/null; then  # as frontier.sh: wheels to /tmp/site
  ls /tmp/site/optuna >/dev/null 2>&1 || python3 -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --upgrade --target /tmp/site $WHL_DIR/*.whl || exit 1
fi
export PYTHONPATH=/tmp/site:$PWD PYTHONUNBUFFERED=1 FDC_JAX_CACHE_DIR=/tmp/fdc_cache FDC_JAX_CPU_DEVICES=1
nvidia-smi -L | tee -a "$LOG"
python3 -c "import jax, mujoco, optuna; print('jax', jax.__version__, jax.devices(), 'mujoco', mujoco.__version__, 'optuna', optuna.__version__)" 2>&1 | grep -v "Failed to import" | tee -a "$LOG"
for seed in "$@"; do
  left=$((END - $(date +%s)))
  [ $left -lt 60 ] && { echo "seed $seed: skipped, $left s left" | tee -a "$LOG"; continue; }
  dir=$OUT/seed$seed; resume=()
  if [ -d "${RESUME_DIR:-/nonexistent}/seed$seed/stages" ]; then cp -r "$RESUME_DIR/seed$seed" "$dir"; resume=(--resume); fi
  echo "seed $seed: start $(date -u +%T), limit $left s ${resume[*]}" | tee -a "$LOG"
  t0=$(date +%s.%N)
  timeout $left python3 studies/compare_tuners.py --config "$CFG" --tuner-seed $seed --out "$dir" \
      --methods "${METHODS:-sobol,optuna_tpe,optuna_cmaes,gradient}" "${resume[@]}" 2>&1 \
      | grep --line-buffered -v "Failed to import" >> "$dir.log"
  echo "seed $seed: exit ${PIPESTATUS[0]}, wall $(awk -v a=$t0 -v b=$(date +%s.%N) 'BEGIN{printf "%.1f", b-a}') s" | tee -a "$LOG"
  grep "^\[\|s0\|wrote" "$dir.log" | tail -15 >> "$LOG"
done
