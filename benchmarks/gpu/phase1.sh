#!/usr/bin/env bash
# GPU suite, phase 1: terms check, Fig. 8 GPU vs CPU, throughput, gradient, the two 10k sweeps.
# Run from the repository root on the GPU machine:
#   bash benchmarks/gpu/phase1.sh [budget_s]      results: $OUT/suite.log and $OUT/results.tgz
# budget_s (default 540) is the deadline of the whole run: every part gets what is left of it.
# PARTS selects parts (default: terms fig8 throughput grad sweep_chain sweep_mjx; also terms_speed,
# precision: the CPU benchmark scripts bench_terms.py and precision.py --quick run on the GPU);
# TP_ARGS and GRAD_ARGS pass options to throughput.py and grad.py.
set -uo pipefail
S=$(date +%s)
BUDGET=${1:-540}
export SUITE_END=$((S + BUDGET))
OUT=${OUT:-/tmp/out}; R=/tmp/r_$S; mkdir -p "$OUT" "$R"
WHL_DIR=${WHL_DIR:-.whl}
PARTS=" ${PARTS:-terms fig8 throughput grad sweep_chain sweep_mjx} "
has() { [[ "$PARTS" == *" $1 "* ]]; }
# The GPU machine's Python has JAX with CUDA but no MuJoCo: wheels of mujoco, mujoco-mjx and what
# they need that is missing there, put in $WHL_DIR, are installed into /tmp/site (first on PYTHONPATH).
# Without wheels, or with SKIP_WHL set, the installed packages are used.
if [ -z "${SKIP_WHL:-}" ] && ls $WHL_DIR/*.whl >/dev/null 2>&1; then
  python3 -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --upgrade --target /tmp/site $WHL_DIR/*.whl || exit 1
fi
export PYTHONPATH=/tmp/site:$PWD PYTHONUNBUFFERED=1 XLA_PYTHON_CLIENT_PREALLOCATE=false
export FDC_JAX_CACHE_DIR=/tmp/fdc_cache GPU_LOCK=/tmp/gpu.lock
PY=${PY:-python3}
el() { echo "[t+$(( $(date +%s) - S ))s]"; }
left() { echo $(( SUITE_END - $(date +%s) )); }
{
  echo "== machine"; date -u; nvidia-smi -L; nvidia-smi --query-gpu=name,memory.total,driver_version,clocks.max.sm,clocks.max.mem --format=csv
  nproc; free -g | head -2; uname -r
  $PY -c "
import sys, jax, jaxlib, numpy, mujoco, importlib
print('python', sys.version.split()[0], 'jax', jax.__version__, 'jaxlib', jaxlib.__version__, 'numpy', numpy.__version__, 'mujoco', mujoco.__version__)
print('devices', jax.devices(), 'backend', jax.default_backend())
from importlib.metadata import version
for m in ['mujoco-mjx','jax-cuda13-plugin','jax-cuda13-pjrt','pandas','pyarrow','scipy','optax','tqdm','matplotlib','trimesh','etils']:
    try: print(' ', m, version(m))
    except Exception as e: print(' ', m, 'MISSING')
from fdc_jax.model.terms import resolve_backend; print('backend auto ->', resolve_backend('auto'))
" 2>&1 | grep --line-buffered -v "Failed to import"
} 2>&1 | tee $R/machine.txt
echo "$(el) start background jobs"
has fig8 && JAX_PLATFORMS=cpu nice -n 5 timeout $(left) $PY benchmarks/gpu/fig8.py cpu /tmp/fig8_$S > $R/fig8_cpu.txt 2>&1 &
has throughput && timeout $(left) $PY benchmarks/gpu/throughput.py --dtype float32 ${TP_ARGS:-} > $R/throughput_f32.txt 2>&1 &
has throughput && timeout $(left) $PY benchmarks/gpu/throughput.py --dtype float64 --reserve 60 ${TP_ARGS:-} > $R/throughput_f64.txt 2>&1 &
has grad && timeout $(left) $PY benchmarks/gpu/grad.py --dtype float32 ${GRAD_ARGS:-} > $R/grad_f32.txt 2>&1 &
has grad && timeout $(left) $PY benchmarks/gpu/grad.py --dtype float64 ${GRAD_ARGS:-} > $R/grad_f64.txt 2>&1 &
has terms && echo "$(el) terms_check" && timeout $(left) $PY benchmarks/gpu/terms_check.py 2>&1 | grep --line-buffered -v "Failed to import" | tee $R/terms_check.txt
has fig8 && echo "$(el) fig8 gpu" && timeout $(left) $PY benchmarks/gpu/fig8.py gpu /tmp/fig8_$S 2>&1 | tee $R/fig8_gpu.txt
if has terms_speed; then
  echo "$(el) terms_speed (under the GPU lock)"
  for dt in float32 float64; do
    flock /tmp/gpu.lock timeout $(left) $PY benchmarks/bench_terms.py --steps 200 --batch 1024 32768 --backend chain mjx --dtype $dt --repeats 3
  done 2>&1 | grep --line-buffered -v "Failed to import" | tee $R/terms_speed.txt
fi
has precision && echo "$(el) precision (under the GPU lock)" && flock /tmp/gpu.lock timeout $(left) $PY benchmarks/precision.py --quick 2>&1 | grep --line-buffered -v "Failed to import" | tee $R/precision.txt
sweep() {  # backend
  local be=$1 t0; t0=$(date +%s.%N)
  echo "sweep $be: start $(date -u +%T)"
  timeout $(left) $PY -c "import sys; from fdc_jax.cli import main; sys.exit(main())" sweep ${SWEEP_DIR:-benchmarks/gpu}/sweep10k_$be.toml --out /tmp/sweep_${S}_$be --overwrite --no-progress 2>&1 | grep --line-buffered -v "Failed to import"
  echo "sweep $be: exit ${PIPESTATUS[0]}, end to end $(awk -v a=$t0 -v b=$(date +%s.%N) 'BEGIN{printf "%.1f", b-a}') s (process start to exit, lock held)"
  $PY - "$be" "$S" <<'PYEOF'
import json, sys, pandas as pd
be, S = sys.argv[1], sys.argv[2]
m = json.load(open(f"/tmp/sweep_{S}_{be}/manifest.json"))
print({k: m.get(k) for k in ("n_rows", "samples_per_trajectory", "batch_rows", "vector_width", "device", "complete")})
print("last_run", m.get("last_run"))
df = pd.read_parquet(f"/tmp/sweep_{S}_{be}/results.parquet")
ok = (df.qd_ratio_max <= 1) & (df.qdd_ratio_max <= 1) & ~df.diverged
print(f"parquet rows {len(df)}, columns {len(df.columns)}, diverged {int(df.diverged.sum())}, within limits {int(ok.sum())}")
print(df[["pos_err_max_mm", "rot_err_max_deg", "qd_ratio_max", "qdd_ratio_max"]].describe().to_string())
PYEOF
}
export -f sweep left el; export S PY
has sweep_chain && echo "$(el) sweep chain (under the GPU lock)" && flock /tmp/gpu.lock bash -c "sweep chain" 2>&1 | tee $R/sweep_chain.txt
echo "$(el) waiting for throughput and grad"
wait
echo "$(el) remaining $(left) s"
if has sweep_mjx && [ "$(left)" -gt 90 ]; then
  echo "$(el) sweep mjx (remaining time as its limit)"
  flock /tmp/gpu.lock bash -c "sweep mjx" 2>&1 | tee $R/sweep_mjx.txt
fi
wait
echo "$(el) done"
for f in machine terms_check fig8_cpu fig8_gpu terms_speed precision throughput_f32 throughput_f64 grad_f32 grad_f64 sweep_chain sweep_mjx; do
  [ -f $R/$f.txt ] && { echo; echo "=================== $f"; grep --line-buffered -v "Failed to import" $R/$f.txt; }
done > $OUT/suite.log
cp /tmp/sweep_${S}_chain/manifest.json $R/sweep_chain_manifest.json 2>/dev/null
cp /tmp/sweep_${S}_mjx/manifest.json $R/sweep_mjx_manifest.json 2>/dev/null
tar czf $OUT/results.tgz -C /tmp r_$S
echo "== summary"
grep -h "overall\|worst relative\|steps/s at batch\|gradient \|memory:\|end to end\|parquet rows\|FAIL\|Error\|error" $R/*.txt | grep --line-buffered -v "Failed to import" | head -60
