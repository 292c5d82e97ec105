#!/usr/bin/env bash
# The rolled-out FDC step kernel by kernel on one GPU (benchmarks/gpu/ncu_step.py). From the repository root:
#   bash benchmarks/gpu/ncu.sh BUDGET_S PART...           PART = DTYPE,VARIANT,BATCH,STEPS
#   bash benchmarks/gpu/ncu.sh 540 float32,nominal,262144,256 float32,nric,262144,256 float64,nominal,262144,128
# Each part runs first without a profiler: it compiles its program into JAX's persistent cache (compiling
# under ncu's instrumentation took minutes), times it and records one run with JAX's profiler (kernel
# times and counts). Then it runs under Nsight Compute, which loads the program from the cache and
# measures the first LAUNCHES kernels (default 1500) of one run: time and DRAM bytes, with the clocks and
# the L2 cache left as they are. Order: the first part, both runs; then the others without, then under ncu.
# A run is skipped or stopped so that all ends within BUDGET_S: a run without a profiler takes at most
# TRACE_S (default 150), one under ncu LIMIT_S (default 240). NCU_ARGS replaces the metrics asked of ncu, e.g.
#   NCU_ARGS="--section SpeedOfLight --section Occupancy --section LaunchStats --print-metric-name name
#             --metrics gpu__time_duration.sum,dram__bytes_read.sum,dram__bytes_write.sum" LAUNCHES=400
# (the summary adds a column per metric of ncu_step.py's EXTRA that ncu returns; not yet run on a card).
# Results: $OUT/ncu_TAG.log (both runs, their summaries) and $OUT/ncu_TAG.csv (ncu's output),
# TAG = DTYPE_VARIANT_BATCH_STEPS.
set -uo pipefail
END=$(( $(date +%s) + ${1:?BUDGET_S} )); shift
OUT=${OUT:-/tmp/out}; mkdir -p "$OUT"; WHL_DIR=${WHL_DIR:-.whl}
if ! python3 -c "import mujoco.mjx" 2>/dev/null; then
  python3 -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --upgrade --target /tmp/site $WHL_DIR/*.whl || exit 1
fi
export PYTHONPATH=/tmp/site:$PWD PYTHONUNBUFFERED=1
export JAX_COMPILATION_CACHE_DIR=/tmp/ncu_cache JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS=0
NCU=$(command -v ncu || ls /usr/local/cuda/bin/ncu /opt/nvidia/nsight-compute/*/ncu 2>/dev/null | head -1)
left() { echo $(( END - $(date +%s) )); }
args() { IFS=, read -r dt var b n <<< "$1"; echo "--dtype $dt --variant $var --batch $b --steps $n"; }
tag() { echo "${1//,/_}"; }
trace() {  # PART: the run without a profiler, at most TRACE_S (default 150)
  local log=$OUT/ncu_$(tag $1).log S=$(date +%s) t=$(( $(left) - 30 ))
  [ "$t" -gt "${TRACE_S:-150}" ] && t=${TRACE_S:-150}
  { nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader; uname -r
    echo "ncu: $NCU, $("$NCU" --version | tail -1)"; echo "== $1, no profiler (at most $t s)"; } | tee "$log"
  if [ "$t" -lt 30 ]; then echo "skipped" | tee -a "$log"; return; fi
  timeout $t python3 -P benchmarks/gpu/ncu_step.py $(args $1) --trace /tmp/trace_$(tag $1) 2>&1 \
    | grep -v "Failed to import" | tee -a "$log"
  echo "exit $?, $(( $(date +%s) - S )) s" | tee -a "$log"
}
profile() {  # PART: the run under ncu, at most LIMIT_S (default 240)
  local log=$OUT/ncu_$(tag $1).log csv=$OUT/ncu_$(tag $1).csv S=$(date +%s) t=$(( $(left) - 15 ))
  [ "$t" -gt "${LIMIT_S:-240}" ] && t=${LIMIT_S:-240}
  echo "== $1, under ncu (at most $t s)" | tee -a "$log"
  if [ "$t" -lt 45 ]; then echo "skipped" | tee -a "$log"; return; fi
  XLA_PYTHON_CLIENT_PREALLOCATE=false timeout -s INT -k 10 $t "$NCU" --profile-from-start off --clock-control none \
    --cache-control none --launch-count ${LAUNCHES:-1500} --csv \
    ${NCU_ARGS:---metrics gpu__time_duration.sum,dram__bytes_read.sum,dram__bytes_write.sum} \
    python3 -P benchmarks/gpu/ncu_step.py $(args $1) > "$csv" 2>> "$log"
  echo "ncu: exit $?, $(( $(date +%s) - S )) s" | tee -a "$log"
  grep "^==" "$csv" | head -20 | tee -a "$log"
  python3 -P benchmarks/gpu/ncu_step.py --summarize "$csv" --steps ${1##*,} 2>&1 | tee -a "$log"
}
trace $1; profile $1; shift  # the first part first, then the others' runs without a profiler, then under ncu
for p in "$@"; do trace $p; done
for p in "$@"; do profile $p; done
