"""The documentation: README.md stays a user's document of at most 250 lines, every relative link
and repository path that README.md, docs/ and the studies' and benchmarks' indexes name exists, and the API reference builds from the
docstrings with `mkdocs build --strict` (a broken docstring or link fails it)."""

from __future__ import annotations

import importlib.util
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
README_MAX_LINES = 250
PAGES = [REPO / "README.md", *sorted((REPO / "docs").rglob("*.md")), REPO / "studies" / "README.md",
         REPO / "benchmarks" / "RESULTS.md", REPO / "benchmarks" / "gpu" / "README.md"]
# Top-level folders of the repository: a path in code that starts with one of them names a file.
TOP = ("fdc_jax/", "studies/", "models/", "benchmarks/", "notebooks/", "tests/", "docs/", ".ci/")
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)\)")          # [text](target) and ![alt](target)
CODE = re.compile(r"```.*?```|`[^`\n]+`", re.S)           # fenced blocks and inline code
TOKEN_STRIP = "`'\",;:()[]"


def links(text: str) -> list[str]:
    """Relative link targets of a Markdown text, without their #fragment."""
    out = []
    for target in LINK.findall(text):
        if re.match(r"^[a-z][a-z0-9+.-]*:", target) or target.startswith("#"):
            continue  # http:, mailto:, an anchor on the same page
        out.append(target.split("#", 1)[0])
    return out


def code_paths(text: str) -> list[str]:
    """Repository paths named in code: tokens that start with a top-level folder, without
    placeholders (`{a,b}`, `*`, `<name>`, `$VAR`, `...`) and without a `:suffix` (`CONFIG:methods`)."""
    out = []
    for span in CODE.findall(text):
        for token in re.split(r"[\s=]+", span):
            token = token.strip(TOKEN_STRIP).split(":", 1)[0].rstrip(".")
            if token.startswith(TOP) and not re.search(r"[{}*<>$]|\.\.\.", token):
                out.append(token)
    return out


def test_readme_is_short():
    n = len((REPO / "README.md").read_text().splitlines())
    assert n <= README_MAX_LINES, f"README.md has {n} lines (at most {README_MAX_LINES}): move the rest to docs/"


def test_link_and_path_extractors():
    text = "see [a](docs/x.md#top), [web](https://a.b), ![f](../img.png), [here](#h)\n" \
           "`python studies/holdout.py --config studies/configs/{a,b}.toml` and `models/panda.xml:tcp`."
    assert links(text) == ["docs/x.md", "../img.png"]
    assert code_paths(text) == ["studies/holdout.py", "models/panda.xml"]


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(REPO)))
def test_every_link_and_path_exists(page):
    text = page.read_text()
    missing = [t for t in links(text) if not (page.parent / t).exists()]
    missing += [p for p in code_paths(text) if not (REPO / p).exists()]
    assert not missing, f"{page.relative_to(REPO)} names files that do not exist: {missing}"


def test_mkdocs_build_strict(tmp_path):
    if importlib.util.find_spec("mkdocs") is None or importlib.util.find_spec("mkdocstrings") is None:
        message = 'mkdocs and mkdocstrings are missing: pip install -e ".[docs]"'
        if os.environ.get("CI", "").lower() == "true":
            pytest.fail(message)
        pytest.skip(message)
    res = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--config-file",
                          str(REPO / "mkdocs.yml"), "--site-dir", str(tmp_path / "site")],
                         cwd=REPO, capture_output=True, text=True, timeout=600)
    warnings = [line for line in res.stderr.splitlines() if not line.startswith("INFO")]
    assert res.returncode == 0, "\n".join(warnings[-40:])
    for page in ("model", "control", "sim", "studies", "paper", "cli"):
        html = (tmp_path / "site" / "api" / page / "index.html").read_text()
        assert f'id="fdc_jax.{page}' in html, f"the API page of fdc_jax.{page} documents nothing"
