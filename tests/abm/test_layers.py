"""abm in layers (docs/layers.md): every old module path is the moved module itself, so old
imports, private names, monkeypatches and pickles keep working; the command line is a
package of small modules, run alike as ``abm``, ``python -m abm`` and ``python -m abm.cli``."""

from __future__ import annotations

import ast
import importlib
import os
import pickle
import subprocess
import sys
from pathlib import Path

import pytest

import abm
from abm.core.laws import DriftLaw

ROOT = Path(__file__).resolve().parents[2]
CORE = (
    "agent", "traits", "laws", "choice", "games", "swarm", "arrays", "kernels", "collect",
    "model", "reporters", "validation", "params", "scenarios", "fields", "fixedmath", "bitgen",
    "pickling", "mesa_compat", "errors", "atomic", "lock", "exits",
)  # fmt: skip
PAGES = ("viz", "viz_app", "viz_page", "viz_inputs", "page")
STUDIES = (
    "explore", "calibrate", "calibrate_noise", "sensitivity", "search", "search_repeats",
    "check", "check_calibrate", "check_sensitivity", "check_search", "discover", "condition",
    "report",
)  # fmt: skip
MOVED = (
    {f"abm.{m}": f"abm.core.{m}" for m in CORE}
    | {f"abm.{m}": f"abm.pages.{m}" for m in PAGES}
    | {f"abm.{m}": f"abm.studies.{m}" for m in STUDIES}
)


def _alias_target(path: Path) -> str | None:
    """The module an old-path file stands for (``sys.modules[__name__] = new``), else None."""
    tree = ast.parse(path.read_text())
    imported = {
        a.asname or a.name: f"{node.module}.{a.name}"
        for node in tree.body
        if isinstance(node, ast.ImportFrom)
        for a in node.names
    }
    for node in tree.body:
        if isinstance(node, ast.Assign) and ast.unparse(node.targets[0]) == "sys.modules[__name__]":
            return imported.get(ast.unparse(node.value))
    return None


def test_the_old_path_files_are_exactly_the_moved_modules():
    found = {
        f"abm.{p.stem}": target
        for p in sorted((ROOT / "abm").glob("*.py"))
        if (target := _alias_target(p)) is not None
    }
    assert found == MOVED
    for old, new in MOVED.items():  # a shim holds nothing else: a docstring and the alias
        tree = ast.parse((ROOT / "abm" / f"{old.split('.')[1]}.py").read_text())
        assert len(tree.body) == 4, old
        assert (ROOT / Path(*new.split("."))).with_suffix(".py").is_file(), new


@pytest.mark.parametrize("old", sorted(set(MOVED) - {"abm.viz_app", "abm.viz_page", "abm.page"}))
def test_an_old_path_is_the_moved_module_itself(old):
    # (the three page modules left out import solara: tests/viz checks them)
    new = importlib.import_module(MOVED[old])
    assert importlib.import_module(old) is new
    assert sys.modules[old] is new
    parent, _, name = old.rpartition(".")
    assert getattr(importlib.import_module(parent), name) is new


def test_importing_abm_gives_the_old_attributes_it_gave():
    """``import abm`` made these modules attributes of the package before the move."""
    before = "agent traits laws choice games arrays collect model reporters validation errors"
    before += " fixedmath mesa_compat atomic exits"
    for name in before.split():
        assert getattr(abm, name) is importlib.import_module(f"abm.core.{name}"), name


def test_a_patch_through_the_old_path_patches_the_module_the_code_runs(monkeypatch):
    import abm.validation as old
    from abm.core import validation

    def refuse(*args, **kwargs):
        raise RuntimeError("patched")

    monkeypatch.setattr(old, "check_int", refuse)
    assert validation.check_int is refuse
    with pytest.raises(RuntimeError, match="patched"):
        validation.check_int("n", 3)


def test_a_class_keeps_its_new_path_and_a_pickle_naming_the_old_paths_loads():
    law = DriftLaw(eta=0.25)
    assert DriftLaw.__module__ == "abm.core.laws"
    data = pickle.dumps(law, protocol=2)  # protocol 2 names a global as two text lines
    assert b"cabm.core.laws\nDriftLaw\n" in data
    old = data.replace(b"cabm.core.", b"cabm.")  # as the pickle was written before the move
    assert b"cabm.laws\nDriftLaw\n" in old and b"abm.core" not in old
    loaded = pickle.loads(old)
    assert type(loaded) is DriftLaw and vars(loaded) == vars(law)


def test_no_module_of_the_command_line_is_long():
    sizes = {p.name: len(p.read_text().splitlines()) for p in (ROOT / "abm" / "cli").glob("*.py")}
    assert len(sizes) >= 16  # one per subcommand, the parser, what they share
    assert max(sizes.values()) <= 600, sizes


def test_abm_python_m_abm_and_python_m_abm_cli_are_one_command(monkeypatch):
    from abm.cli import build_parser

    monkeypatch.setenv("COLUMNS", "100")  # argparse wraps the help to the terminal's width
    expected = build_parser().format_help()
    for module in ("abm", "abm.cli"):
        done = subprocess.run(
            [sys.executable, "-m", module, "--help"],
            cwd=ROOT, capture_output=True, text=True, timeout=120, env={**os.environ},
        )  # fmt: skip
        assert done.returncode == 0, done.stderr
        assert done.stdout == expected, module
