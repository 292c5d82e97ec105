"""The notebooks run: each jupytext source executes top to bottom in a fresh kernel with the quick
settings (FDC_NB_QUICK=1), and each committed .ipynb holds the same cells as its .py, no outputs."""

from __future__ import annotations

import os
import time
from pathlib import Path

import jax
import jupytext
import nbformat
import pytest
from nbclient import NotebookClient

REPO = Path(__file__).resolve().parents[1]
NOTEBOOKS = REPO / "notebooks"
NAMES = ("tradeoff_frontier", "tuning")
_CELL_TIMEOUT = 600  # [s] per cell; a whole quick run takes 15-30 s warm, 30-70 s with a cold cache


def cells(nb) -> list[tuple[str, str, list]]:
    """(type, source, tags) of every cell."""
    return [(c.cell_type, c.source, list(c.get("metadata", {}).get("tags", []))) for c in nb.cells]


def execute(name: str, env: dict[str, str]) -> tuple[nbformat.NotebookNode, float]:
    """Run notebooks/<name>.py in a python3 kernel (ipykernel of this interpreter) with `env` set
    and no other FDC_NB_* variable of the calling environment."""
    nb = jupytext.read(NOTEBOOKS / f"{name}.py")
    client = NotebookClient(nb, timeout=_CELL_TIMEOUT, kernel_name="python3",
                            resources={"metadata": {"path": str(NOTEBOOKS)}})
    t0 = time.perf_counter()
    inherited = {k: v for k, v in os.environ.items() if not k.startswith("FDC_NB_")}
    client.execute(env={**inherited, **env})
    return nb, time.perf_counter() - t0


def outputs_text(nb) -> str:
    """Everything the code cells printed."""
    return "\n".join(o.get("text", "") for c in nb.cells if c.cell_type == "code" for o in c.outputs
                     if o.get("output_type") == "stream")


def images(nb) -> int:
    """Number of figures the code cells displayed."""
    return sum("image/png" in o.get("data", {}) for c in nb.cells if c.cell_type == "code" for o in c.outputs)


@pytest.fixture
def quick_env() -> dict[str, str]:
    """Quick settings, the test session's compilation cache (set by conftest), inline figures."""
    env = {"FDC_NB_QUICK": "1", "MPLBACKEND": "module://matplotlib_inline.backend_inline"}
    if jax.config.jax_compilation_cache_dir:
        env["FDC_JAX_CACHE_DIR"] = str(jax.config.jax_compilation_cache_dir)
    return env


@pytest.mark.parametrize("name", NAMES)
def test_ipynb_matches_its_py_source(name):
    text = jupytext.read(NOTEBOOKS / f"{name}.py")
    paired = nbformat.read(NOTEBOOKS / f"{name}.ipynb", as_version=4)
    assert cells(paired) == cells(text), (
        f"notebooks/{name}.ipynb is out of date: run `jupytext --sync notebooks/{name}.py`")
    for c in paired.cells:
        if c.cell_type == "code":
            assert c.outputs == [] and c.execution_count is None, (
                f"notebooks/{name}.ipynb holds outputs: run `jupytext --to ipynb notebooks/{name}.py`")


def test_tradeoff_frontier_runs(quick_env, tmp_path):
    from fdc_jax.control.gains import paper
    from fdc_jax.studies.gains_file import gains_to_json
    tuned = tmp_path / "tuned_gains.json"  # any valid gains file exercises the tuned-point code
    gains_to_json(paper(f_cut=150.0), tuned)
    nb, seconds = execute("tradeoff_frontier", {**quick_env, "FDC_NB_TUNED_GAINS": str(tuned)})
    text = outputs_text(nb)
    assert "tiny sweep: 48 rows" in text
    assert f"tuned gains from {tuned}" in text
    assert "measured front: " in text and "hypervolume " in text  # fdc_jax.measure_front's figures
    assert images(nb) == 4  # two frontier figures, the rank-correlation map, partial dependence
    print(f"tradeoff_frontier: {seconds:.1f} s")


def test_tuning_runs(quick_env):
    nb, seconds = execute("tuning", quick_env)
    text = outputs_text(nb)
    assert "12 gradient steps" in text and "tuned:" in text
    assert images(nb) == 2  # history, joint rates before and after
    print(f"tuning: {seconds:.1f} s")
