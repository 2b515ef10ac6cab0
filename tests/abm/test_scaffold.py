"""`abm new`: a ready scenario package after each template, installed in a fresh virtualenv
as an outside package would be, known to every abm command there; its tests and report
read the outputs its model declares, and its model pickles."""

from __future__ import annotations

import ast
import copy
import importlib
import os
import pickle
import re
import socket
import subprocess
import sys
import sysconfig
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from packaging.utils import canonicalize_name

from abm.cli import main
from abm.explore import load_spec
from abm.scaffold import SPACES, TEMPLATES, class_name, package_name, render
from abm.viz_page import SpaceFigure, trait_names_of

ROOT = Path(__file__).resolve().parents[2]


ACCEPTED = (
    "name must be ASCII letters, digits, '_' and '-', starting with a letter and ending in a "
    "letter or digit, not a Python keyword"
)


@pytest.mark.parametrize(
    ("name", "message"),
    [
        ("-x", ACCEPTED),  # after `--`: argparse would read it as an option
        ("--", ACCEPTED),
        ("_", ACCEPTED),  # a Python identifier, but no project name (PEP 508)
        ("_swarm", ACCEPTED),
        ("swarm_", ACCEPTED),
        ("swarm-", ACCEPTED),
        ("1abc", ACCEPTED),
        ("my.swarm", ACCEPTED),
        ("my swarm", ACCEPTED),
        ("caf\u00e9", ACCEPTED),
        ("class", "got 'class', a keyword"),
        ("None", "got 'None', a keyword"),
        ("numpy", "a module named 'numpy' is already importable"),
        ("foraging", "a scenario named 'foraging' is already installed"),
        ("taken", "already exists"),
        pytest.param("a" * 65, "name must be at most 64 characters; got 65", id="a*65"),
        pytest.param("a" * 10**5, "at most 64 characters; got 100000", id="a*100000"),
        pytest.param("-" * 10**5, ACCEPTED, id="-*100000"),
    ],
)
def test_a_bad_name_is_one_line_and_exit_2(tmp_path, monkeypatch, capsys, name, message):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "taken").mkdir()
    assert main(["new", "--", name]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["taken"]  # nothing written


def test_a_name_like_an_option_is_refused_by_the_parser(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["new", "-x"]) == 2
    assert "the following arguments are required: name" in capsys.readouterr().err
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("name", ["a", "a-b", "My-Swarm2", "pd_net", "a--b"])
def test_an_accepted_name_is_a_project_name_and_its_package_an_identifier(name):
    """'-' is allowed and normalised: the project and the scenario keep the name, the
    package is the name with '_' for '-' (a-b -> a_b)."""
    pkg = package_name(name)
    assert pkg == name.replace("-", "_") and pkg.isidentifier()
    project = tomllib.loads(render(name)["pyproject.toml"])["project"]
    assert canonicalize_name(project["name"], validate=True)  # PEP 508, as pip checks it
    assert project["name"] == name


def test_a_bad_space_or_template_is_a_usage_error(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["new", "swarm", "--space", "hex"]) == 2
    assert "invalid choice: 'hex'" in capsys.readouterr().err
    assert main(["new", "swarm", "--template", "boids"]) == 2
    assert "invalid choice: 'boids'" in capsys.readouterr().err
    assert main(["new", "swarm", "--template", "grid", "--space", "network"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert "--space network does not go with --template grid" in err[0]
    assert not (tmp_path / "swarm").exists()


#: (template, space) of every kind of package `abm new` writes, and each one's name.
KINDS = [*(("game", space) for space in SPACES), ("grid", None), ("swarm", None)]


def _name(template: str, space: str | None) -> str:
    return f"scaffold-{template}" + (f"-{space}" if space else "")


def _new(template: str, space: str | None, name: str) -> list[str]:
    return ["new", name, "--template", template, *(["--space", space] if space else [])]


def _import_class(monkeypatch, folder: Path, pkg: str) -> type:
    monkeypatch.syspath_prepend(str(folder))
    return getattr(importlib.import_module(pkg), class_name(pkg))


@pytest.fixture
def forget_packages():
    """Unload the packages a test imported from its tmp_path (one name per test)."""
    before = set(sys.modules)
    yield
    for mod in set(sys.modules) - before:
        if mod.startswith("scaffold_"):
            del sys.modules[mod]


@pytest.mark.parametrize(("template", "space"), KINDS)
def test_each_template_gives_a_model_that_runs_declares_its_outputs_and_pickles(
    tmp_path, monkeypatch, capsys, forget_packages, template, space
):
    name = _name(template, space)
    pkg = package_name(name)
    monkeypatch.chdir(tmp_path)
    assert main(_new(template, space, name)) == 0
    out = capsys.readouterr().out
    assert f"pip install -e {tmp_path / name}" in out and f"abm run {name}," in out
    written = sorted(str(p.relative_to(tmp_path / name)) for p in (tmp_path / name).rglob("*"))
    assert [p for p in written if "." in p] == sorted(render(name, space, template))
    for text in render(name, space, template).values():  # every placeholder filled
        assert not re.search(r"__[A-Z][A-Z_]*__", text), text
    cls = _import_class(monkeypatch, tmp_path / name, pkg)
    assert cls.__name__ == "".join(p.capitalize() for p in pkg.split("_")) + "Model"
    model = cls(n_agents=12, n_steps=4, rng=2)
    metrics = model.run()
    assert metrics["steps"] == 4
    assert len(model.agents) == 12
    np.testing.assert_allclose(model.traits.sum(axis=1), 1.0)
    assert cls(n_agents=12, n_steps=4, rng=2).run() == metrics  # the same seed, the same run
    frame = model.datacollector.get_model_vars_dataframe()
    assert cls.outputs and set(cls.outputs) <= set(metrics) & set(frame.columns)
    # a copy made mid-run goes on to the same run, bit for bit
    half = cls(n_agents=12, n_steps=4, rng=2)
    half.step()
    for clone in (pickle.loads(pickle.dumps(half)), copy.deepcopy(half)):
        assert clone.run() == metrics
        pd.testing.assert_frame_equal(clone.datacollector.get_model_vars_dataframe(), frame)
        agents = model.datacollector.get_agent_vars_dataframe()
        pd.testing.assert_frame_equal(clone.datacollector.get_agent_vars_dataframe(), agents)
    spec = load_spec(f"{pkg}.model:{cls.__name__}", quick=True)
    assert spec.scenario == f"{pkg}.model:{cls.__name__}"
    view = SpaceFigure(model, trait_names_of(model))  # what `abm viz` draws of it
    assert view.png(model).startswith(b"\x89PNG") and len(view.dots.get_offsets()) == 12
    if template == "game":
        assert 0 <= metrics["cooperating"] <= 1
        assert list(frame.columns) == [
            "mean_cooperation", "std_cooperation", "mean_defection", "std_defection",
            "cooperating", "mean_payoff",
        ]  # fmt: skip
        assert spec.readings() == [{"eta": 0.0}, {"eta": 0.5}]
    elif template == "grid":
        assert type(model.grid).__name__ == "OrthogonalMooreGrid"
        assert 0 <= metrics["grass"] <= 1 and view.layer[0] == "grass"  # the page's layer
        assert spec.readings() == [{"regrowth": 1.0}, {"regrowth": 0.0}]
    else:
        assert type(model.space).__module__.startswith("mesa.experimental.continuous_space")
        assert model.space.agent_positions.shape == (12, 2)
        assert spec.readings() == [{"eta": 0.0}, {"eta": 0.5}]


#: Per template: an output, the line of its model's metrics() that gives it, and a
#: generated test that reads it.
DROPPED = {
    "game": ("mean_cooperation", '"mean_cooperation": self.mean_cooperation,', "without_learning"),
    "grid": ("grass", '"grass": self.grass,', "full_regrowth_keeps"),
    "swarm": ("spread", '"spread": self.spread,', "a_crowd_never_pays"),
}


#: The declaration of a generated model's outputs (its tuple the group).
_DECLARED = re.compile(r"outputs: ClassVar\[tuple\[str, \.\.\.\]\] = (\(.*\))")


def _pytest(folder: Path, *args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), str(folder)])}
    return subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", *args],
        cwd=folder, env=env, capture_output=True, text=True, timeout=600,
    )  # fmt: skip


@pytest.mark.parametrize("template", TEMPLATES)
def test_an_edit_that_drops_an_output_fails_the_tests_naming_it_and_the_model(
    tmp_path, monkeypatch, template
):
    """The generated tests and report read ``outputs``: an output the model stops giving, or
    stops declaring, fails them with a message naming the output and the model."""
    name = f"edited-{template}"
    monkeypatch.chdir(tmp_path)
    assert main(["new", name, "--template", template]) == 0
    folder, cls = tmp_path / name, class_name(package_name(name))
    model_py = folder / package_name(name) / "model.py"
    original = model_py.read_text()
    output, line, reader = DROPPED[template]
    assert line in original
    # 1. metrics() no longer gives it (still declared)
    model_py.write_text(original.replace(line, ""))
    done = _pytest(folder, "-k", "gives_every_output or report_section")
    assert done.returncode == 1, done.stdout
    assert (
        f"{cls}.outputs declares the output '{output}' but {cls}'s metrics() does not give it"
    ) in done.stdout
    assert f"{cls}.outputs declares ['{output}'] but its metrics() do not give them" in (
        done.stdout
    )  # the report section's run
    # 2. no longer declared: the tests that read it say so
    declared = _DECLARED.search(original)
    kept = tuple(o for o in ast.literal_eval(declared.group(1)) if o != output)
    model_py.write_text(original.replace(declared.group(1), repr(kept)))
    done = _pytest(folder, "-k", reader)
    assert done.returncode == 1, done.stdout
    assert f"reads the output '{output}', which {cls}.outputs no longer declares" in done.stdout
    # as written, the same tests pass
    model_py.write_text(original)
    done = _pytest(folder, "-k", f"gives_every_output or {reader}")
    assert done.returncode == 0, done.stdout


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


#: Per template: the package's name, the options of `abm new`, what it prints of it, the
#: start of its line in `abm list` and its report section's title.
INSTALLED = {
    "game": ("pd-net", ["--space", "network"], "(game, network)", "PdNetModel(n_agents=50, eta=0.1",
             "cooperation as the traits learn"),
    "grid": ("graze", ["--template", "grid"], "(grid)", "GrazeModel(n_agents=30, width=15",
             "grass and grazing as the grass regrows"),
    "swarm": ("flock", ["--template", "swarm"], "(swarm)", "FlockModel(n_agents=50, size=10",
              "the swarm as its members learn"),
}  # fmt: skip


@pytest.mark.parametrize("template", TEMPLATES)
def test_a_new_package_installs_in_a_fresh_venv_and_every_command_knows_it(tmp_path, template):
    """The scaffold, `pip install -e` (offline: no index, no build isolation) into a venv
    whose only link to this checkout is a .pth file, then abm list / run / sweep / viz
    --dry-run / reproduce and the package's own tests, all run by the venv's interpreter."""
    name, options, kind, listed, title = INSTALLED[template]
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    python = str(venv / "bin" / "python")
    purelib = subprocess.run(
        [python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
        capture_output=True, text=True, check=True,
    ).stdout.strip()  # fmt: skip
    # this checkout first, then the packages of the interpreter running the tests
    Path(purelib, "abm_checkout.pth").write_text(f"{ROOT}\n{sysconfig.get_paths()['purelib']}\n")
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}

    # commands run in the package's folder, as its README has them (`python -m` puts the
    # working directory first on sys.path: in its parent, a folder named as the package
    # would be imported instead of the package installed)
    home = tmp_path / name

    def run(*args: str, cwd: Path = home) -> str:
        done = subprocess.run(args, cwd=cwd, env=env, capture_output=True, text=True, timeout=900)
        assert done.returncode == 0, f"{args}\n{done.stdout}\n{done.stderr}"
        return done.stdout

    abm = (python, "-m", "abm.cli")
    wrote = run(*abm, "new", name, *options, cwd=tmp_path)
    assert f"wrote the scenario {name!r} {kind}" in wrote
    pip = (sys.executable, "-m", "pip", "--python", python, "install", "--no-deps")
    run(*pip, "--no-build-isolation", "--no-index", "-q", "-e", str(tmp_path / name))
    assert f"{name}: {listed}" in run(*abm, "list")
    tests = (tmp_path / name / "tests" / f"test_{package_name(name)}.py").read_text()
    out = run(python, "-m", "pytest", "-q", "-p", "no:cacheprovider")
    assert f"{tests.count(chr(10) + 'def test_')} passed" in out
    shown = run(*abm, "run", name, "--seed", "1", "--param", "n_steps=5")
    declared = _DECLARED.search((tmp_path / name / package_name(name) / "model.py").read_text())
    for output in ast.literal_eval(declared.group(1)):
        assert output in shown, (output, shown)
    swept = tmp_path / "sweep"
    run(*abm, "sweep", name, "--param", "n_steps=3,5", "--replications", "2", "--seed", "1",
        "--engine", "serial", "--no-progress", "--out", str(swept))  # fmt: skip
    rows = run(
        python,
        "-c",
        f"from abm.sweep import read_results; print(len(read_results({str(swept)!r})))",
    )
    assert rows.strip() == "4"  # 2 design points x 2 replications
    shown = run(*abm, "viz", name, "--dry-run", "--port", str(_free_port()))
    assert " -m solara run " in shown
    run(*abm, "reproduce", "--quick", "--only", name, "--no-progress", "--out", "report")
    report = (home / "report" / "report.md").read_text()
    assert f"## {name}: {title}" in report
