#!/usr/bin/env bash
# Tuner seeds of compare_tuners.py side by side on one GPU machine (one process per run).
#
#   SEEDS="1 2 3" bash studies/gpu_seeds.sh BUDGET_S CONFIG:METHODS:NAME [CONFIG:METHODS:NAME ...]
#
# Each CONFIG:METHODS:NAME and seed N runs
#   python studies/compare_tuners.py --config CONFIG --methods METHODS --tuner-seed N --resume
#       --out $OUT/NAME/seedN
# with its log beside it ($OUT/NAME/seedN.log). --resume continues a run of an earlier call whose
# folder was put back under $OUT (RESUME_FROM=DIR copies DIR/* there first). Every run is ended at
# BUDGET_S - 30 s so that what it wrote comes back. The card (nvidia-smi) goes to $OUT/device.txt.
# Wheels in .whl/ (or $WHL_DIR) are installed into /tmp/site first; SKIP_WHL=1 skips that.
set -uo pipefail

budget=${1:?usage: gpu_seeds.sh BUDGET_S CONFIG:METHODS:NAME ...}
shift
OUT=${OUT:-/tmp/out}
mkdir -p "$OUT"
start=$SECONDS
if [ -z "${SKIP_WHL:-}" ]; then
    python3 -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --upgrade \
        --target /tmp/site "${WHL_DIR:-.whl}"/*.whl || exit 1
fi
export PYTHONPATH="/tmp/site:$PWD${PYTHONPATH:+:$PYTHONPATH}" PYTHONUNBUFFERED=1
export XLA_PYTHON_CLIENT_PREALLOCATE=false  # the runs share the card
export FDC_JAX_CACHE_DIR="${FDC_JAX_CACHE_DIR:-/tmp/jax_cache}"
if [ -n "${RESUME_FROM:-}" ]; then cp -r "$RESUME_FROM"/. "$OUT"/; fi
{ nvidia-smi --query-gpu=name,memory.total,driver_version,clocks.max.sm --format=csv; nproc
  python3 -c 'import jax, mujoco; print("jax", jax.__version__, jax.devices(), "mujoco", mujoco.__version__)'
  git rev-parse HEAD 2>/dev/null; } > "$OUT/device.txt" 2>&1
left=$((budget - 30 - (SECONDS - start)))
for spec in "$@"; do
    IFS=: read -r cfg methods name <<< "$spec"
    for s in ${SEEDS:-1 2 3}; do
        mkdir -p "$OUT/$name"
        timeout "$left" python3 studies/compare_tuners.py --config "$cfg" --methods "$methods" \
            --tuner-seed "$s" --resume --out "$OUT/$name/seed$s" > "$OUT/$name/seed$s.log" 2>&1 &
    done
done
wait
for f in "$OUT"/*/seed*.log; do echo "== $f"; tail -n 4 "$f"; done
echo "elapsed: $((SECONDS - start)) s"
