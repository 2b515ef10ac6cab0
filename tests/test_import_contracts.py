"""The import contracts of pyproject.toml's [tool.importlinter] hold: the framework imports
no scenario and no report, the scenarios no report, abm's core no study, page or command
line, and no package's modules import each other in a circle (lint-imports)."""

import os
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: lint-imports, run by this interpreter (import-linter has no ``python -m`` entry point)
LINT_IMPORTS = "import sys; from importlinter.cli import lint_imports_command as c; sys.exit(c())"


def test_the_import_contracts_hold():
    pytest.importorskip("importlinter", reason="import-linter is not installed (the test extra)")
    contracts = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["importlinter"]
    names = [c["name"] for c in contracts["contracts"]]
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]),
    }
    out = subprocess.run(
        [sys.executable, "-c", LINT_IMPORTS, "--no-cache"],
        cwd=ROOT, env=env, capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    report = out.stdout + out.stderr
    assert out.returncode == 0, report
    assert f"Contracts: {len(names)} kept, 0 broken." in report, report
    for name in names:
        assert f"{name} KEPT" in report, name
