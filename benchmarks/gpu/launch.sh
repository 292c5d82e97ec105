#!/usr/bin/env bash
# Per-step launch overhead of the rolled-out FDC step on one GPU: scan unroll factors x XLA command
# buffers, nominal and NRIC, chain backend, float32 and float64, one process per (dtype, flags).
#
#   bash benchmarks/gpu/launch.sh [budget_s]      # default 480 s; results in $OUT/launch.log
#
# XLA_VARIANTS lists the XLA_FLAGS settings tried ("default" leaves XLA_FLAGS unset), separated by ';';
# DTYPES the dtypes (default "float32 float64"). Each setting's metrics are saved and compared with the
# first setting's at the end (throughput.py --compare): a flag may change rounding, never results.
set -uo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/../.."
OUT=${OUT:-/tmp/out}; mkdir -p "$OUT"
budget=${1:-480}
export SUITE_END=$(( $(date +%s) + budget )) PYTHONUNBUFFERED=1 PYTHONPATH=$PWD${PYTHONPATH:+:$PYTHONPATH}
WHL_DIR=${WHL_DIR:-.whl}
if [ -z "${SKIP_WHL:-}" ] && ls $WHL_DIR/*.whl >/dev/null 2>&1; then
  python3 -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --upgrade --target /tmp/site $WHL_DIR/*.whl || exit 1
  export PYTHONPATH=/tmp/site${PYTHONPATH:+:$PYTHONPATH}
fi
log=$OUT/launch.log
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader | tee "$log"
python3 -c "import jax; print('jax', jax.__version__, jax.devices())" | tee -a "$log"
UNROLL=${UNROLL:-1 8 32}
BATCH=${BATCH:-131072 262144}
IFS=';' read -ra variants <<< "${XLA_VARIANTS:-default;--xla_gpu_enable_command_buffer=FUSION,CUBLAS,CUBLASLT,CUSTOM_CALL,WHILE,CONDITIONAL}"
for dtype in ${DTYPES:-float32 float64}; do
  i=0
  for v in "${variants[@]}"; do
    i=$((i + 1))
    echo "== $dtype XLA_FLAGS=$v" | tee -a "$log"
    left=$(( SUITE_END - $(date +%s) ))
    if [ "$left" -lt 30 ]; then echo "skipped: $left s of the budget left" | tee -a "$log"; continue; fi
    if [ "$v" = default ]; then flags=""; else flags="$v"; fi
    XLA_FLAGS="$flags" timeout "$left" python3 benchmarks/gpu/throughput.py --dtype $dtype \
      --backend chain --variant nominal nric --batch $BATCH --unroll $UNROLL --save /tmp/launch_${dtype}_$i 2>&1 \
      | grep -v "^WARNING" | tee -a "$log"
    if [ "$i" -gt 1 ]; then
      echo "metrics against setting 1 (${variants[0]}):" | tee -a "$log"
      python3 benchmarks/gpu/throughput.py --compare /tmp/launch_${dtype}_$i /tmp/launch_${dtype}_1 | tee -a "$log"
    fi
  done
done
