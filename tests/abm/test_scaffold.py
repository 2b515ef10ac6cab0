"""`abm new`: a ready scenario package, installed in a fresh virtualenv as an outside
package would be, and known to every abm command there."""

from __future__ import annotations

import importlib
import os
import re
import socket
import subprocess
import sys
import sysconfig
from pathlib import Path

import numpy as np
import pytest

from abm.cli import main
from abm.explore import load_spec
from abm.scaffold import SPACES, class_name, render

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize(
    ("name", "message"),
    [
        ("1swarm", "must be a Python identifier after replacing '-' by '_'"),
        ("my.swarm", "must be a Python identifier"),
        ("my swarm", "must be a Python identifier"),
        ("class", "not a keyword"),
        ("numpy", "a module named 'numpy' is already importable"),
        ("foraging", "a scenario named 'foraging' is already installed"),
        ("taken", "already exists"),
    ],
)
def test_a_bad_name_is_one_line_and_exit_2(tmp_path, monkeypatch, capsys, name, message):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "taken").mkdir()
    assert main(["new", name]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["taken"]  # nothing written


def test_a_bad_space_is_a_usage_error(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["new", "swarm", "--space", "hex"]) == 2
    assert "invalid choice: 'hex'" in capsys.readouterr().err
    assert not (tmp_path / "swarm").exists()


@pytest.mark.parametrize("space", SPACES)
def test_each_space_gives_a_model_that_runs_and_declares_its_reading_space(
    tmp_path, monkeypatch, capsys, space
):
    name = f"scaffold-{space}"
    pkg = name.replace("-", "_")
    monkeypatch.chdir(tmp_path)
    assert main(["new", name, "--space", space]) == 0
    assert f"pip install -e {tmp_path / name}" in capsys.readouterr().out
    written = sorted(str(p.relative_to(tmp_path / name)) for p in (tmp_path / name).rglob("*"))
    assert [p for p in written if "." in p] == sorted(render(name, space))
    for text in render(name, space).values():  # every placeholder of the templates filled
        assert not re.search(r"__[A-Z][A-Z_]*__", text), text
    monkeypatch.syspath_prepend(str(tmp_path / name))
    try:
        module = importlib.import_module(pkg)
        cls = getattr(module, class_name(pkg))
        assert cls.__name__ == "".join(p.capitalize() for p in pkg.split("_")) + "Model"
        model = cls(n_agents=12, n_steps=4, rng=2)
        metrics = model.run()
        assert metrics["steps"] == 4 and 0 <= metrics["cooperating"] <= 1
        space_obj = model.space if space == "continuous" else model.grid
        assert len(space_obj.agents if space != "continuous" else model.agents) == 12
        np.testing.assert_allclose(model.traits.sum(axis=1), 1.0)
        again = cls(n_agents=12, n_steps=4, rng=2)
        assert again.run() == metrics  # the same seed, the same run
        frame = model.datacollector.get_model_vars_dataframe()
        assert list(frame.columns) == [
            "mean_cooperation", "std_cooperation", "mean_defection", "std_defection",
            "cooperating", "mean_payoff",
        ]  # fmt: skip
        spec = load_spec(f"{pkg}.model:{cls.__name__}", quick=True)
        assert spec.scenario == f"{pkg}.model:{cls.__name__}"
        assert spec.readings() == [{"eta": 0.0}, {"eta": 0.5}]
    finally:
        for mod in [m for m in sys.modules if m == pkg or m.startswith(f"{pkg}.")]:
            del sys.modules[mod]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_a_new_package_installs_in_a_fresh_venv_and_every_command_knows_it(tmp_path):
    """The scaffold, `pip install -e` (offline: no index, no build isolation) into a venv
    whose only link to this checkout is a .pth file, then abm list / run / viz --dry-run /
    reproduce and the package's own tests, all run by the venv's interpreter."""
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

    def run(*args: str, cwd: Path = tmp_path) -> str:
        done = subprocess.run(args, cwd=cwd, env=env, capture_output=True, text=True)
        assert done.returncode == 0, f"{args}\n{done.stdout}\n{done.stderr}"
        return done.stdout

    abm = (python, "-m", "abm.cli")
    wrote = run(*abm, "new", "pd-net", "--space", "network")
    assert "wrote the scenario 'pd-net' (network)" in wrote
    pip = (sys.executable, "-m", "pip", "--python", python, "install", "--no-deps")
    run(*pip, "--no-build-isolation", "--no-index", "-q", "-e", str(tmp_path / "pd-net"))
    assert "pd-net: PdNetModel(n_agents=50, eta=0.1" in run(*abm, "list")
    out = run(python, "-m", "pytest", "-q", "-p", "no:cacheprovider", cwd=tmp_path / "pd-net")
    assert "7 passed" in out
    assert "cooperating" in run(*abm, "run", "pd-net", "--seed", "1", "--param", "n_steps=5")
    shown = run(*abm, "viz", "pd-net", "--dry-run", "--port", str(_free_port()))
    assert " -m solara run " in shown
    run(*abm, "reproduce", "--quick", "--only", "pd-net", "--no-progress", "--out", "report")
    report = (tmp_path / "report" / "report.md").read_text()
    assert "## pd-net: cooperation as the traits learn" in report
