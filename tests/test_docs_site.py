"""The documentation site builds with no warning (`mkdocs build --strict`): every link, anchor
and API reference resolves, offline."""

from __future__ import annotations

import importlib.util
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

needs_mkdocs = pytest.mark.skipif(
    importlib.util.find_spec("mkdocs") is None
    or importlib.util.find_spec("mkdocstrings_handlers") is None,
    reason="mkdocs or mkdocstrings-python is not installed (the `docs` extra)",
)


@needs_mkdocs
def test_the_site_builds_strictly(tmp_path):
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1", "PYTHONPATH": str(ROOT)}
    site = tmp_path / "site"
    done = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(site)],
        cwd=ROOT, env=env, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-4000:]
    assert "WARNING" not in done.stderr, done.stderr[-4000:]
    # every reference page rendered its modules from the docstrings
    for page in sorted((ROOT / "docs" / "reference").glob("*.md")):
        html = (site / "reference" / page.stem / "index.html").read_text()
        for module in re.findall(r"^::: (\S+)", page.read_text(), re.MULTILINE):
            assert f'id="{module}"' in html, (page.name, module)
    # offline: no page loads a script, a stylesheet or a font from the network
    remote = re.compile(r"<(?:script|link)\b[^>]*\b(?:src|href)=\"(?:https?:)?//")
    for html in site.rglob("*.html"):
        text = html.read_text()
        assert not remote.search(text), (html, remote.search(text))
        assert "fonts.googleapis.com" not in text and "fonts.gstatic.com" not in text, html


def test_every_abm_module_has_its_reference():
    """A module of the framework the API reference does not render is a module whose
    docstrings nobody reads on the site: each has its ``::: abm...`` line."""
    referenced = set()
    for page in (ROOT / "docs" / "reference").glob("*.md"):
        referenced |= set(re.findall(r"^::: (\S+)", page.read_text(), re.MULTILINE))
    modules = set()
    for path in (ROOT / "abm").rglob("*.py"):
        parts = path.relative_to(ROOT).with_suffix("").parts
        if parts[-1] == "__main__" or "templates" in parts:
            continue
        modules.add(".".join(parts[:-1] if parts[-1] == "__init__" else parts))
    assert not modules - referenced, sorted(modules - referenced)


def test_every_page_is_in_the_nav():
    """A page of docs/ the site's navigation does not list is a page nobody finds (the strict
    build refuses it too; this says which)."""
    nav = (ROOT / "mkdocs.yml").read_text()
    pages = [p.relative_to(ROOT / "docs").as_posix() for p in (ROOT / "docs").rglob("*.md")]
    missing = [p for p in pages if f" {p}\n" not in nav]
    assert not missing, f"add to mkdocs.yml's nav: {missing}"


def test_the_tracking_page_shows_its_script():
    script = (ROOT / "scripts" / "example_tracking.py").read_text()
    body = script.split('"""\n\n', 1)[1]  # the script less its docstring
    page = (ROOT / "docs" / "scenarios" / "tracking.md").read_text()
    assert f"```python\n{body}```" in page


def test_the_readme_links_resolve():
    """README.md is read on its own (GitHub, PyPI): each relative link names a file here."""
    readme = (ROOT / "README.md").read_text()
    links = re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", readme)
    local = [link for link in links if "://" not in link]
    assert len(local) >= 10
    assert not [link for link in local if not (ROOT / link).is_file()]


def test_ci_runs_the_readme_test_command_verbatim_then_ruff():
    readme = (ROOT / "README.md").read_text()
    command = "bash scripts/bootstrap.sh && .venv/bin/python -m pytest -n 2"
    assert f"```bash\n{command}\n```" in readme
    lines = (ROOT / ".ci" / "run").read_text().splitlines()
    assert lines.index(command) < lines.index(
        ".venv/bin/ruff check . && .venv/bin/ruff format --check ."
    )
