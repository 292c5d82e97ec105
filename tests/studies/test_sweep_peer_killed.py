"""A distributed sweep whose peer process is killed mid-run: the survivor ends at once with one line
naming the batches kept, and a one-process `--resume` computes only the missing batches and ends
with exactly the rows of an uninterrupted run (none lost, none twice)."""

from __future__ import annotations

import re
import signal
import time

import pandas as pd

from test_sweep_distributed import CONFIG as DISTRIBUTED, _free_port, _sweep

N_BATCHES = 16
# test_sweep_distributed's sweep, longer (so the batches after the first take a while) and in 16 batches;
# its fixed vector_width keeps the rows independent of the process count
CONFIG = (DISTRIBUTED.replace('name = "two_processes"', 'name = "killed_peer"').replace("duration = 0.05", "duration = 0.3")
          .replace("n = 4\n", f"n = {2 * N_BATCHES}\n"))
assert CONFIG.count("duration = 0.3") == CONFIG.count(f"n = {2 * N_BATCHES}") == 1


def _parts(out):
    return {p.name: (p.stat().st_mtime_ns, p.read_bytes()) for p in sorted((out / "parts").glob("part-*.parquet"))}


def test_a_killed_peer_ends_the_survivor_in_one_line_and_resume_loses_nothing(tmp_path):
    cfg = tmp_path / "killed.toml"
    cfg.write_text(CONFIG)
    out = tmp_path / "two"
    port = _free_port()
    procs = [_sweep(cfg, out, "--coordinator", f"127.0.0.1:{port}", "--num-processes", "2", "--process-id", str(i))
             for i in range(2)]
    survivor, victim = procs
    deadline = time.monotonic() + 600
    while not ((out / "parts").is_dir() and any((out / "parts").glob("part-*.parquet"))):
        assert survivor.poll() is None and victim.poll() is None, survivor.stdout.read() if survivor.poll() else ""
        assert time.monotonic() < deadline, "no batch written in 600 s"
        time.sleep(0.01)
    victim.send_signal(signal.SIGKILL)
    killed = time.monotonic()
    rc = survivor.wait(timeout=120)
    took = time.monotonic() - killed
    text = survivor.stdout.read()
    victim.wait()
    lines = [ln for ln in text.splitlines() if ln.startswith("fdc-jax sweep:")]
    assert rc == 1 and "Traceback" not in text and len(lines) == 1, (rc, text[-3000:])
    # at once: not after jax.distributed's heartbeat timeout (100 s), which the shutdown would wait for
    assert took < 30, took
    saved = _parts(out)
    match = re.search(r"lost a peer during batch \d+ .*; (\d+) of (\d+) batches are saved in (\S+): run the sweep "
                      r"again with --resume$", lines[0])
    assert match, lines[0]
    assert (int(match[1]), int(match[2]), match[3]) == (len(saved), N_BATCHES, str(out / "parts"))
    assert 1 <= len(saved) < N_BATCHES, sorted(saved)  # killed mid-run: something kept, something left

    resumed = _sweep(cfg, out, "--resume")
    assert resumed.wait(timeout=600) == 0, resumed.stdout.read()
    after = _parts(out)
    assert len(after) == N_BATCHES and all(after[name] == saved[name] for name in saved)  # kept, not recomputed
    one = _sweep(cfg, tmp_path / "one")
    assert one.wait(timeout=600) == 0, one.stdout.read()
    a = pd.read_parquet(tmp_path / "one" / "results.parquet")
    b = pd.read_parquet(out / "results.parquet")
    assert list(b["row_id"]) == list(range(len(a)))
    # the kept rows came from two processes of one device each, the rest from one process
    assert set(b["device"]) == set(a["device"]) | {"cpu:cpu x2"}
    pd.testing.assert_frame_equal(a.drop(columns="device"), b.drop(columns="device"), check_exact=True)
