"""The scripts under studies/ are drivers: short, and importing the package only (never another script,
never through sys.path). Their reusable logic lives in fdc_jax/studies/ and fdc_jax/paper/."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
STUDIES = REPO / "studies"
MAX_LINES = 150
# scripts still over MAX_LINES, each with its line count as a ceiling: the list may only shrink
OVER_LIMIT: dict[str, int] = {}


def _scripts():
    return sorted(STUDIES.glob("*.py"))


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
    return sorted(bad, key=lambda b: int(b.split(":")[0].split()[1]))


@pytest.mark.parametrize("path", _scripts(), ids=lambda p: p.name)
def test_script_is_a_short_driver(path):
    n = len(path.read_text().splitlines())
    ceiling = OVER_LIMIT.get(path.name, MAX_LINES)
    assert n <= ceiling, f"studies/{path.name}: {n} lines, over {ceiling} (move its logic into the package)"
    bad = problems(path, {p.stem for p in _scripts()} - {path.stem})
    assert not bad, f"studies/{path.name}: " + "; ".join(bad)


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
    good = tmp_path / "y.py"
    good.write_text("import sys\nfrom fdc_jax.studies.compare_run import run\nsys.exit(0)\n")
    assert problems(good, {"compare_tuners"}) == []
