#!/usr/bin/env bash
# The rolled-out FDC step under Nsight Compute (benchmarks/gpu/ncu_step.py): every kernel of a few steps,
# timed, with its DRAM traffic. Run from the repository root:
#   bash benchmarks/gpu/ncu.sh [DTYPE] [BATCH] [STEPS]          results: $OUT/ncu.csv, $OUT/ncu.log
# The program is compiled first in a process without the profiler, into JAX's persistent compilation
# cache, so that the profiled process loads it instead of compiling under the profiler's
# instrumentation (which was slow: minutes). LIMIT_S bounds the profiled run (default 300 s).
set -uo pipefail
DT=${1:-float32}; B=${2:-262144}; N=${3:-4}; OUT=${OUT:-/tmp/out}; mkdir -p "$OUT"; WHL_DIR=${WHL_DIR:-.whl}
if ! python3 -c "import mujoco.mjx" 2>/dev/null; then
  python3 -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --upgrade --target /tmp/site $WHL_DIR/*.whl || exit 1
fi
export PYTHONPATH=/tmp/site:$PWD PYTHONUNBUFFERED=1
export JAX_COMPILATION_CACHE_DIR=/tmp/ncu_cache JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS=0
NCU=$(command -v ncu || ls /usr/local/cuda/bin/ncu /opt/nvidia/nsight-compute/*/ncu 2>/dev/null | head -1)
{ nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader; uname -r; echo "ncu: $NCU"; "$NCU" --version | tail -1; } | tee "$OUT/ncu.log"
S=$(date +%s)
python3 -P benchmarks/gpu/ncu_step.py --dtype $DT --batch $B --steps $N 2>&1 | grep -v "Failed to import" | tee -a "$OUT/ncu.log"
echo "unprofiled run (compiles into the cache): $(( $(date +%s) - S )) s" | tee -a "$OUT/ncu.log"
S=$(date +%s)
timeout ${LIMIT_S:-300} "$NCU" --profile-from-start off --clock-control none --csv \
  --metrics gpu__time_duration.sum,dram__bytes_read.sum,dram__bytes_write.sum \
  python3 -P benchmarks/gpu/ncu_step.py --dtype $DT --batch $B --steps $N > "$OUT/ncu.csv" 2>> "$OUT/ncu.log"
echo "ncu: exit $?, $(( $(date +%s) - S )) s" | tee -a "$OUT/ncu.log"
tail -5 "$OUT/ncu.log"
python3 -P benchmarks/gpu/ncu_step.py --summarize "$OUT/ncu.csv" --steps $N 2>&1 | tee -a "$OUT/ncu.log"
