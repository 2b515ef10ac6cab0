"""docs/writing-a-scenario.md cannot rot: its file blocks are the shipped files, its
Python blocks run (in order, in one fresh interpreter) and its shell blocks run."""

from __future__ import annotations

import ast
import os
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
GUIDE = ROOT / "docs" / "writing-a-scenario.md"
BLOCK = re.compile(r"^```(\w+)([^\n]*)\n(.*?)^```$", re.DOTALL | re.MULTILINE)


def blocks() -> list[tuple[str, str, str]]:
    """(language, file or "", code) for every fenced block of the guide."""
    out = []
    for lang, info, code in BLOCK.findall(GUIDE.read_text()):
        m = re.search(r"file=(\S+)", info)
        out.append((lang, m.group(1) if m else "", code))
    return out


def test_guide_has_every_part():
    langs = [(lang, bool(f)) for lang, f, _ in blocks()]
    assert ("python", True) in langs and ("python", False) in langs
    assert ("bash", False) in langs and ("toml", True) in langs
    files = {f for _, f, _ in blocks() if f}
    assert {"models/foraging/model.py", "models/foraging/agents.py"} <= files


@pytest.mark.parametrize("path", sorted({f for _, f, _ in blocks() if f}))
def test_file_blocks_are_the_shipped_files(path):
    shown = [code for lang, f, code in blocks() if f == path]
    text = (ROOT / path).read_text()
    for code in shown:
        if path == "pyproject.toml":  # an excerpt: every entry it shows is in the file
            shipped = tomllib.loads(text)["project"]["entry-points"]
            for group, entries in tomllib.loads(code)["project"]["entry-points"].items():
                assert entries.items() <= shipped[group].items(), group
        else:
            assert code == text, f"{path} differs from its block in the guide"


def _code_lines(path: Path) -> int:
    """Lines that are neither blank, comments nor docstrings."""
    source = path.read_text()
    docs: set[int] = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Module | ast.ClassDef | ast.FunctionDef) and ast.get_docstring(
            node
        ):
            docs.update(range(node.body[0].lineno, node.body[0].end_lineno + 1))
    lines = enumerate(source.splitlines(), 1)
    return sum(1 for i, t in lines if i not in docs and t.strip() and not t.strip().startswith("#"))


def test_model_code_stays_about_a_page():
    """The issue's budget: a new scenario in about 150 lines of model code."""
    folder = ROOT / "models" / "foraging"
    assert _code_lines(folder / "model.py") + _code_lines(folder / "agents.py") <= 150


def test_python_and_shell_blocks_run(tmp_path):
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}"}
    python = "\n\n".join(code for lang, f, code in blocks() if lang == "python" and not f)
    shell = [code for lang, f, code in blocks() if lang == "bash" and not f]
    # the shell blocks first: the Python blocks read the sweep they write
    for code in shell:
        for line in code.strip().splitlines():
            done = subprocess.run(
                line, shell=True, cwd=tmp_path, env=env, capture_output=True, text=True
            )
            assert done.returncode == 0, f"{line}\n{done.stdout}\n{done.stderr}"
    (tmp_path / "guide.py").write_text(python)
    done = subprocess.run(
        [sys.executable, "guide.py"], cwd=tmp_path, env=env, capture_output=True, text=True
    )
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "report-foraging" / "report.md").is_file()


def test_framework_example_is_its_script_and_runs(tmp_path):
    page = (ROOT / "docs" / "guide" / "new.md").read_text()
    section = page[page.index("## The framework's pieces") :]
    code = re.search(r"```python\n(.*?)```", section, re.DOTALL).group(1)
    script = ROOT / "docs" / "readme_framework.py"
    assert script.read_text().endswith(code)
    done = subprocess.run(
        [sys.executable, str(script)], cwd=tmp_path, capture_output=True, text=True
    )
    assert done.returncode == 0, done.stderr
    assert "mean_boldness" in done.stdout
