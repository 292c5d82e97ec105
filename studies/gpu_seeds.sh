#!/usr/bin/env bash
# Tuner seeds of compare_tuners.py side by side on one GPU machine (one process per run).
#
#   SEEDS="1 2 3" bash studies/gpu_seeds.sh BUDGET_S CONFIG:METHODS:NAME[:cpu[:SEEDS]] ...
#
# Each CONFIG:METHODS:NAME and seed N runs
#   python studies/compare_tuners.py --config CONFIG --methods METHODS --tuner-seed N --resume
#       --out $OUT/NAME/seedN
# with its log beside it ($OUT/NAME/seedN.log). A spec's fourth field `cpu` runs it on the host's
# cores (JAX_PLATFORMS=cpu; empty: the card): the gradient tuner's checkpointed rollouts are
# sequential and the card does not run them faster than the cores do, so they go there while the
# samplers use the card. A fifth field, seeds with commas (1,2), replaces $SEEDS for that spec. Each NAME's run folders are packed into
# $OUT/NAME.tar.gz at the end (the device returns files a few folders deep only: the stages and the
# gradient runs sit deeper). --resume continues a run of an earlier call whose files were put back
# under $OUT (RESUME_FROM=DIR copies DIR/* there first and unpacks its NAME.tar.gz). Every run is
# ended at BUDGET_S - 40 s so that what it wrote is packed and comes back. The card (nvidia-smi)
# and a hash of the code that ran (the same command here tells which commit it was) go to
# $OUT/device.txt.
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
if [ -n "${RESUME_FROM:-}" ]; then
    cp -r "$RESUME_FROM"/. "$OUT"/
    for t in "$OUT"/*.tar.gz; do [ -e "$t" ] && tar -xzf "$t" -C "$OUT" && rm "$t"; done
fi
{ nvidia-smi --query-gpu=name,memory.total,driver_version,clocks.max.sm --format=csv; nproc
  python3 -c 'import jax, mujoco; print("jax", jax.__version__, jax.devices(), "mujoco", mujoco.__version__)'
  # the device copy's git metadata need not be the working tree's: hash the code that ran instead
  echo "code sha256 $(find fdc_jax studies -name '*.py' | LC_ALL=C sort | xargs cat | sha256sum | cut -c1-16)"
} > "$OUT/device.txt" 2>&1
left=$((budget - 40 - (SECONDS - start)))
for spec in "$@"; do
    IFS=: read -r cfg methods name platform seeds <<< "$spec"
    seeds=${seeds:-${SEEDS:-1 2 3}}
    for s in ${seeds//,/ }; do
        mkdir -p "$OUT/$name"
        echo "$name seed$s: ${platform:-default platform}" >> "$OUT/device.txt"
        env ${platform:+JAX_PLATFORMS=$platform} timeout "$left" python3 studies/compare_tuners.py --config "$cfg" --methods "$methods" \
            --tuner-seed "$s" --resume --out "$OUT/$name/seed$s" > "$OUT/$name/seed$s.log" 2>&1 &
    done
done
wait
for spec in "$@"; do
    IFS=: read -r _ _ name _ <<< "$spec"
    tar -czf "$OUT/$name.tar.gz" -C "$OUT" "$name" && find "$OUT/$name" -mindepth 1 -maxdepth 1 -type d -exec rm -rf {} +
done
for f in "$OUT"/*/seed*.log; do echo "== $f"; tail -n 4 "$f"; done
echo "elapsed: $((SECONDS - start)) s"
