"""The scripts under studies/, benchmarks/ (benchmarks/gpu/ too) and notebooks/ (the jupytext sources)
import only the package `fdc_jax`, the standard library and third-party libraries: never another
script or a test module, never through sys.path or by file. What they share lives in the package
(fdc_jax/studies/, fdc_jax/paper/; for the benchmarks fdc_jax/common/benchmarking.py,
fdc_jax/sim/benchmark_problem.py, the peers fdc_jax/sim/numpy_peer.py and pinocchio_peer.py, the
MuJoCo C reference fdc_jax/model/mujoco_reference.py). The study scripts are also short drivers."""

from __future__ import annotations

import ast
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
STUDIES = REPO / "studies"
MAX_LINES = 150
# scripts still over MAX_LINES, each with its line count as a ceiling: the list may only shrink
OVER_LIMIT: dict[str, int] = {}


SCRIPT_DIRS = ("studies", "benchmarks", "benchmarks/gpu", "notebooks")  # every folder of scripts


def _scripts():
    return sorted(STUDIES.glob("*.py"))


def _all_scripts():
    return sorted(p for d in SCRIPT_DIRS for p in (REPO / d).glob("*.py"))


def local_modules() -> set[str]:
    """Module names that only a script's own folder or a sys.path edit could import: the stems of
    every script and test file (not of a virtual environment or other folder inside the clone),
    less the standard library's."""
    files = [*_all_scripts(), *(REPO / "tests").rglob("*.py")]
    return {p.stem for p in files} - set(sys.stdlib_module_names) - {"__init__"}


def problems(path: Path, siblings: set[str]) -> list[str]:
    """What keeps `path` from being a driver: sys.path edits, imports of a sibling script (by module
    name, or by file through importlib or runpy)."""
    tree = ast.parse(path.read_text())
    bad = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and node.attr == "path" and isinstance(node.value, ast.Name) \
                and node.value.id == "sys":
            bad.append(f"line {node.lineno}: sys.path")
        elif isinstance(node, ast.Import):
            bad += [f"line {node.lineno}: imports the script {a.name}" for a in node.names
                    if a.name.split(".")[0] in siblings]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module \
                and node.module.split(".")[0] in siblings:
            bad.append(f"line {node.lineno}: imports the script {node.module}")
        elif isinstance(node, ast.ImportFrom) and node.level > 0:
            bad.append(f"line {node.lineno}: a relative import")
        elif isinstance(node, ast.Attribute) and node.attr in ("spec_from_file_location", "run_path"):
            bad.append(f"line {node.lineno}: loads a file as a module ({node.attr})")
        elif isinstance(node, ast.Call) and node.args and isinstance(node.args[0], ast.Constant) \
                and isinstance(node.args[0].value, str) and node.args[0].value.split(".")[0] in siblings \
                and getattr(node.func, "attr", getattr(node.func, "id", "")) in ("import_module", "__import__"):
            bad.append(f"line {node.lineno}: imports the script {node.args[0].value}")
    return sorted(bad, key=lambda b: int(b.split(":")[0].split()[1]))


@pytest.mark.parametrize("path", _scripts(), ids=lambda p: p.name)
def test_script_is_a_short_driver(path):
    n = len(path.read_text().splitlines())
    ceiling = OVER_LIMIT.get(path.name, MAX_LINES)
    assert n <= ceiling, f"studies/{path.name}: {n} lines, over {ceiling} (move its logic into the package)"
    bad = problems(path, {p.stem for p in _scripts()} - {path.stem})
    assert not bad, f"studies/{path.name}: " + "; ".join(bad)


@pytest.mark.parametrize("path", [p for p in _all_scripts() if p.parent != STUDIES],
                         ids=lambda p: str(p.relative_to(REPO)))
def test_script_imports_only_the_package(path):
    """benchmarks/, benchmarks/gpu/ and notebooks/: no sibling script, no test module, no sys.path."""
    bad = problems(path, local_modules() - {path.stem})
    assert not bad, f"{path.relative_to(REPO)}: " + "; ".join(bad)


def test_every_script_folder_is_checked():
    """The folders exist and hold scripts, and the local names include the moved helpers' old names."""
    for d in SCRIPT_DIRS:
        assert list((REPO / d).glob("*.py")), f"{d}/ holds no script"
    names = local_modules()
    assert {"bench_rollout", "peer_numpy", "test_robot", "compare_fronts"} <= names
    assert not {"os", "sys", "json", "fdc_jax"} & names


def test_the_allow_list_only_shrinks():
    """Every allowed script still exists and is still over the limit: a script brought under it leaves the list."""
    for name, ceiling in OVER_LIMIT.items():
        n = len((STUDIES / name).read_text().splitlines())
        assert MAX_LINES < n <= ceiling, f"studies/{name}: {n} lines; take it off OVER_LIMIT"


def test_the_checker_sees_a_script_that_is_no_driver(tmp_path):
    bad = tmp_path / "x.py"
    bad.write_text("import sys\nsys.path.insert(0, '.')\nimport compare_tuners\nfrom peak_tails import f\n"
                   "import importlib.util\nimportlib.util.spec_from_file_location('m', 'studies/holdout.py')\n")
    found = problems(bad, {"compare_tuners", "peak_tails"})
    assert len(found) == 4 and "sys.path" in found[0] and "spec_from_file_location" in found[-1]
    lazy = tmp_path / "z.py"
    lazy.write_text("def f():\n    import bench_rollout as br\n    import importlib\n"
                    "    return importlib.import_module('gpulock')\n")
    found = problems(lazy, {"bench_rollout", "gpulock"})
    assert len(found) == 2 and "bench_rollout" in found[0] and "gpulock" in found[1]
    good = tmp_path / "y.py"
    good.write_text("import sys\nfrom fdc_jax.studies.compare_run import run\nsys.exit(0)\n")
    assert problems(good, {"compare_tuners"}) == []


@pytest.mark.parametrize("name, extra", [("holdout", []), ("gradient_check", []),
                                         ("peak_tails", ["--picks", "p.json"])])
def test_a_missing_config_is_one_line_and_exit_2(name, extra, tmp_path, capsys):
    from testlib import load_study
    with pytest.raises(SystemExit) as e:
        load_study(name).main(["--config", str(tmp_path / "none.toml"), "--out", str(tmp_path / "o"), *extra])
    err = capsys.readouterr().err
    assert e.value.code == 2 and "Traceback" not in err and "none.toml" in err.splitlines()[-1]


BAD_INPUT = [  # (script, arguments, words of the one line it ends in)
    ("compare_fronts", ["{tmp}/none.toml"], "No such file"),
    ("compare_fronts", ["--pick-from", "{tmp}", "--out", "{tmp}/o"], "--pick-from: no"),
    ("compare_fronts", ["--runs-from", "{tmp}", "--out", "{tmp}/o"], "--runs-from: no recorded runs"),
    ("frontier_summary", ["{tmp}/none.parquet", "--out", "{tmp}/o"], "no such file"),
    ("peers_summary", ["--dir", "{tmp}"], "no rows.json"),
    ("peers_compare", ["--arms", "nope", "--out", "{tmp}/o"], "no model for 'nope'"),
    ("peers_compare", ["--kinds", "knee", "--out", "{tmp}/o"], "--kinds among"),
    ("constraint_saturation", ["--duration", "-1"], "--duration > 0"),
    ("tuning_rule", ["--n", "0", "--out", "{tmp}/o"], "'design.n' must be > 0"),
    ("nric_sizing", ["--arm", "{tmp}/none.xml", "tcp", "{tmp}/none.json", "--out", "{tmp}/o"], "no such file"),
]


@pytest.mark.parametrize("name, args, says", BAD_INPUT, ids=[f"{n} {a[0]}" for n, a, _ in BAD_INPUT])
def test_bad_input_is_one_line_and_exit_2(name, args, says, tmp_path, capsys):
    from testlib import load_study
    argv = [a.format(tmp=tmp_path) for a in args]
    try:
        code = load_study(name).main(argv)
    except SystemExit as e:
        code = e.code
    err = capsys.readouterr().err
    assert code == 2 and "Traceback" not in err and says in err.strip().splitlines()[-1]


@pytest.mark.parametrize("name, args, says", [
    ("sizing_fit", ["heldout", "--arms", "nope"], "no model models/nope.xml"),
    ("sizing_indy7", ["--per-kind", "0"], "--per-kind >= 1")])
def test_bad_arguments_of_a_script_without_main(name, args, says):
    import subprocess
    r = subprocess.run([sys.executable, str(STUDIES / f"{name}.py"), *args], capture_output=True, text=True,
                       cwd=REPO, timeout=300)
    assert r.returncode == 2 and "Traceback" not in r.stderr and says in r.stderr
