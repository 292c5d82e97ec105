"""studies/gpu_seeds.sh: one process per config and seed, each NAME's run folders packed into
NAME.tar.gz (the device returns files a few folders deep only), the logs left beside them, and a
packed earlier call unpacked again for --resume (compare_tuners.py replaced by a stub here)."""

from __future__ import annotations

import os
import subprocess
import tarfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]

STUB = """#!/usr/bin/env bash
# python3 stand-in: compare_tuners.py writes a deep file under --out and says whether it resumed
if [ "$1" = studies/compare_tuners.py ]; then
    while [ $# -gt 0 ]; do [ "$1" = --out ] && out=$2; shift; done
    [ -f "$out/stages/pick.json" ] && echo "resumed $out" || echo "fresh $out"
    mkdir -p "$out/stages" "$out/gradient_s0.5" && echo '{}' > "$out/stages/pick.json"
    echo 'x' > "$out/gradient_s0.5/history.csv"; echo 'rows' > "$out/results.csv"
else
    echo "stub $*"
fi
"""


def _run(tmp_path, out, **env):
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir(exist_ok=True)
    (bin_dir / "python3").write_text(STUB)
    (bin_dir / "python3").chmod(0o755)
    e = {**os.environ, "PATH": f"{bin_dir}:{os.environ['PATH']}", "OUT": str(out), "SKIP_WHL": "1",
         "SEEDS": "1 2", **env}
    return subprocess.run(["bash", str(REPO / "studies" / "gpu_seeds.sh"), "120", "cfg.toml:sobol:runs"],
                          cwd=REPO, env=e, capture_output=True, text=True, timeout=60)


def test_runs_are_packed_and_unpacked_for_resume(tmp_path):
    out = tmp_path / "out"
    r = _run(tmp_path, out)
    assert r.returncode == 0, r.stderr
    assert sorted(p.name for p in (out / "runs").iterdir()) == ["seed1.log", "seed2.log"]  # folders packed away
    assert "fresh" in (out / "runs" / "seed1.log").read_text()
    with tarfile.open(out / "runs.tar.gz") as t:
        names = set(t.getnames())
    assert {"runs/seed1/stages/pick.json", "runs/seed2/gradient_s0.5/history.csv", "runs/seed2/results.csv"} <= names
    assert "code sha256" in (out / "device.txt").read_text()
    # a later call given the packed files back resumes from them
    back = tmp_path / "back"
    back.mkdir()
    (back / "runs.tar.gz").write_bytes((out / "runs.tar.gz").read_bytes())
    r = _run(tmp_path, tmp_path / "out2", RESUME_FROM=str(back))
    assert r.returncode == 0, r.stderr
    assert "resumed" in (tmp_path / "out2" / "runs" / "seed2.log").read_text()


def test_a_spec_names_its_platform_and_seeds(tmp_path):
    out = tmp_path / "out"
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    # the stub says which platform it was given and writes a file for the packing
    (bin_dir / "python3").write_text('#!/usr/bin/env bash\nif [ "$1" = studies/compare_tuners.py ]; then\n'
                                     '  while [ $# -gt 0 ]; do [ "$1" = --out ] && out=$2; shift; done\n'
                                     '  mkdir -p "$out"; echo "platform=${JAX_PLATFORMS:-none}"; fi\n')
    (bin_dir / "python3").chmod(0o755)
    e = {k: v for k, v in os.environ.items() if k != "JAX_PLATFORMS"}
    e.update(PATH=f"{bin_dir}:{os.environ['PATH']}", OUT=str(out), SKIP_WHL="1", SEEDS="1 2")
    r = subprocess.run(["bash", str(REPO / "studies" / "gpu_seeds.sh"), "120", "a.toml:sobol:card",
                        "b.toml:gradient:cores:cpu:3,5"], cwd=REPO, env=e, capture_output=True, text=True,
                       timeout=60)
    assert r.returncode == 0, r.stderr
    assert sorted(p.name for p in (out / "card").iterdir()) == ["seed1.log", "seed2.log"]  # $SEEDS
    assert sorted(p.name for p in (out / "cores").iterdir()) == ["seed3.log", "seed5.log"]  # the spec's own
    assert "platform=none" in (out / "card" / "seed1.log").read_text()
    assert "platform=cpu" in (out / "cores" / "seed5.log").read_text()
    assert "cores seed3: cpu" in (out / "device.txt").read_text()
