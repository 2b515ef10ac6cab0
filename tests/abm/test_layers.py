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
STUDIES = ("explore", "calibrate", "sensitivity", "search", "search_repeats", "check")
STUDIES += ("discover", "condition", "report")
MOVED = (
    {f"abm.{m}": f"abm.core.{m}" for m in CORE}
    | {f"abm.{m}": f"abm.pages.{m}" for m in PAGES}
    | {f"abm.{m}": f"abm.studies.{m}" for m in STUDIES}
    | {"abm.calibrate_noise": "abm.studies.calibrate.noise"}
    | {f"abm.check_{m}": f"abm.studies.check.{m}" for m in ("calibrate", "sensitivity", "search")}
)
#: the studies split into packages (a module each over ~600 lines before): what their
#: __init__ gives is every name the one module gave
PACKAGES = ("explore", "calibrate", "sensitivity", "check")
#: the longest module abm may hold (Mesa keeps its modules small and single-purpose)
MAX_LINES = 600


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
        path = ROOT / Path(*new.split("."))
        assert path.with_suffix(".py").is_file() or (path / "__init__.py").is_file(), new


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


def test_the_old_sweep_package_and_each_of_its_submodules_are_the_moved_ones():
    """``abm.sweep`` is ``abm.studies.sweep``, and so is every submodule: a package alias
    alone would make ``import abm.sweep.storage`` load storage a second time, from the new
    package's folder, with a second copy of every class."""
    from abm.studies import sweep

    old_files = [p.name for p in (ROOT / "abm" / "sweep").iterdir() if p.suffix == ".py"]
    assert old_files == ["__init__.py"]  # the alias; its submodules have no files of their own
    found = sorted(p.stem for p in (ROOT / "abm" / "studies" / "sweep").glob("*.py"))
    assert sorted(sweep.SUBMODULES) == [m for m in found if m != "__init__"]
    assert "storage" in sweep.SUBMODULES and "integrity" in sweep.SUBMODULES
    assert importlib.import_module("abm.sweep") is sweep
    for name in sweep.SUBMODULES:
        new = importlib.import_module(f"abm.studies.sweep.{name}")
        assert importlib.import_module(f"abm.sweep.{name}") is new, name
        assert sys.modules[f"abm.sweep.{name}"] is new, name
        assert getattr(importlib.import_module("abm.sweep"), name) is new, name


def test_a_fresh_process_importing_the_old_sweep_paths_first_loads_each_module_once():
    code = (
        "import sys\n"
        "import abm.sweep.storage as old\n"
        "from abm.sweep.runner import SweepSummary\n"
        "from abm.sweep import storage, folder\n"
        "import abm.studies.sweep.storage as new\n"
        "from abm.studies.sweep.runner import SweepSummary as New\n"
        "assert old is storage is new and SweepSummary is New\n"
        "assert folder.SweepFolderError is new.SweepFolderError\n"
        "prefixes = ('abm.sweep', 'abm.studies.sweep')\n"
        "mods = {id(m): m for k, m in sys.modules.items() if k.startswith(prefixes)}\n"
        "files = [m.__file__ for m in mods.values()]\n"
        "assert len(files) == len(set(files)), sorted(files)\n"
        "print(len(mods))\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    from abm.studies import sweep

    assert int(done.stdout) == len(sweep.SUBMODULES) + 1  # the package and each submodule once


@pytest.mark.parametrize("name", PACKAGES)
def test_a_split_study_gives_every_name_its_one_module_gave(name):
    """Names other modules, tests, analysis/ and docs import from the old path."""
    package = importlib.import_module(f"abm.studies.{name}")
    assert importlib.import_module(f"abm.{name}") is package
    parts = [p.stem for p in (ROOT / "abm" / "studies" / name).glob("*.py") if p.stem != "__init__"]
    assert len(parts) >= 3, parts
    for public in getattr(package, "__all__", ()):
        assert hasattr(package, public), public
    if name == "explore":
        from abm.explore import (  # noqa: F401
            RESAMPLES,
            ExploreSpec,
            Target,
            block_log_density,
            block_test,
            load_spec,
            moderated_se,
            paper_noise,
            rank_probability,
            read_targets,
            reading_posterior,
            run_explore,
            score,
            screened,
            truth_probability,
            variance_prior,
        )  # fmt: skip


@pytest.mark.parametrize(
    ("old", "new", "name"),
    [
        ("abm.explore", "abm.studies.explore.spec", "Target"),
        ("abm.sensitivity", "abm.studies.sensitivity.design", "Factor"),
        ("abm.sweep.folder", "abm.studies.sweep.folder", "SweepFolderError"),
        ("abm.check", "abm.studies.check.explore", "ExploreCheck"),
    ],
)
def test_a_pickle_naming_a_studys_old_path_loads_the_moved_class(old, new, name):
    cls = getattr(importlib.import_module(new), name)
    assert cls.__module__ == new and getattr(importlib.import_module(old), name) is cls
    if name == "Target":
        value = cls(table="T", label="n", metric="m", paper=1.0, se=0.5)
    elif name == "Factor":
        value = cls("x", 0.0, 1.0)
    elif name == "ExploreCheck":
        value = cls("zero-sum", truths=3)
    else:
        value = cls("a folder")
    data = pickle.dumps(value, protocol=2)
    assert f"c{new}\n{name}\n".encode() in data
    before = data.replace(f"c{new}\n".encode(), f"c{old}\n".encode())  # as written before
    loaded = pickle.loads(before)
    assert type(loaded) is cls
    assert (str(loaded) == str(value)) if name == "SweepFolderError" else (loaded == value)


def test_no_module_of_abm_is_long():
    """One concept per module: no file under abm/ over MAX_LINES lines (none is exempt)."""
    sizes = {
        str(p.relative_to(ROOT)): len(p.read_text().splitlines())
        for p in (ROOT / "abm").rglob("*.py")
    }
    assert len(sizes) > 100
    long = {path: n for path, n in sizes.items() if n > MAX_LINES}
    assert long == {}, long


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
