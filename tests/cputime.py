"""A pytest plugin for measuring the suite on a busy machine: CPU seconds per test file.

    python -m pytest -p cputime tests/control/test_x.py      # (tests/ on sys.path: run from the repo)

Wall time is noise where other jobs share the cores; the CPU seconds a file's tests spend (this
process's threads and the children it waited for, from `os.times`) are what it costs a 2-core CI
machine. Prints one line per file, the longest first, and writes them to $FDC_JAX_CPUTIME if set.
"""

from __future__ import annotations

import os
from collections import defaultdict

import pytest

_cpu: dict[str, float] = defaultdict(float)
_wall: dict[str, float] = defaultdict(float)


def _now() -> tuple[float, float]:
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system, t.elapsed


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item, nextitem):
    cpu0, wall0 = _now()
    yield
    cpu1, wall1 = _now()
    path = item.nodeid.split("::")[0]
    _cpu[path] += cpu1 - cpu0
    _wall[path] += wall1 - wall0


def pytest_terminal_summary(terminalreporter):
    if not _cpu:
        return
    lines = [f"{_cpu[p]:8.1f} s cpu {_wall[p]:8.1f} s wall  {p}" for p in sorted(_cpu, key=lambda p: -_cpu[p])]
    terminalreporter.write_sep("=", "CPU seconds per test file")
    for line in lines:
        terminalreporter.write_line(line)
    if os.environ.get("FDC_JAX_CPUTIME"):
        with open(os.environ["FDC_JAX_CPUTIME"], "a") as f:
            f.write("\n".join(lines) + "\n")
