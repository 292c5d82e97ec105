"""What the GPU suite's scripts share: an exclusive GPU lock for timed sections, a deadline, parallel compiles.

Importing it also puts the repository, benchmarks/ (bench_rollout's benchmark problem) and
tests/model/ (test_robot's MuJoCo C reference) on sys.path.
"""
import contextlib
import fcntl
import os
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
for p in (REPO, REPO / "benchmarks", REPO / "tests" / "model"):
    if str(p) not in sys.path:
        sys.path.insert(0, str(p))
LOCK = os.environ.get("GPU_LOCK", "/tmp/gpu.lock")
END = float(os.environ.get("SUITE_END", "inf"))


def left() -> float:
    return END - time.time()


@contextlib.contextmanager
def gpu(label=""):
    """Hold the suite's exclusive GPU lock (timed sections of every process take it)."""
    t0 = time.time()
    with open(LOCK, "a") as f:
        fcntl.flock(f, fcntl.LOCK_EX)
        w = time.time() - t0
        try:
            yield w
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)
            if w > 1:
                print(f"[lock] {label}: waited {w:.1f} s, held {time.time() - t0 - w:.1f} s", flush=True)


def compile_iter(builders: dict, workers: int = 8):
    """Lower and compile {key: () -> Lowered} in threads; yield (key, compiled or None, seconds) in key order.

    Lowering (tracing) holds the GIL, XLA's compile releases it, so the threads pipeline the two.
    """
    def one(k, build):
        t0 = time.perf_counter()
        try:
            c = build().compile()
        except Exception as e:  # report and go on
            print(f"[compile] {k} FAILED: {type(e).__name__}: {str(e)[:400]}", flush=True)
            c = None
        return c, time.perf_counter() - t0
    ex = ThreadPoolExecutor(max_workers=workers)
    futs = {k: ex.submit(one, k, b) for k, b in builders.items()}
    try:
        for k, fu in futs.items():
            while not fu.done():
                if left() < 3:
                    print(f"[compile] {k}: not compiled before the deadline", flush=True)
                    break
                time.sleep(0.2)
            if fu.done():
                c, s = fu.result()
                yield k, c, s
            else:
                yield k, None, float("nan")
    finally:
        ex.shutdown(wait=False, cancel_futures=True)
