"""`abm viz`: finds each scenario's app beside its model and serves it on loopback."""

from __future__ import annotations

import sys

import pytest

from abm.cli import build_parser, main, scenario_app, viz_command


def test_viz_defaults_to_loopback_and_port_8765():
    args = build_parser().parse_args(["viz", "zero-sum"])
    assert (args.host, args.port) == ("127.0.0.1", 8765)


def test_viz_finds_the_app_beside_the_scenario_model():
    app = scenario_app("zero-sum")
    assert app.name == "app.py" and app.parent.name == "zero_sum"


def test_viz_command_runs_solara_bound_to_the_given_address(tmp_path):
    cmd = viz_command(tmp_path / "app.py", "127.0.0.1", 9000)
    assert cmd[:4] == [sys.executable, "-m", "solara", "run"]
    assert cmd[cmd.index("--host") + 1] == "127.0.0.1"
    assert cmd[cmd.index("--port") + 1] == "9000"


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["viz", "no-such-scenario"], "scenario must be one of"),
        (["viz", "zero-sum", "--port", "0"], "--port must be between 1 and 65535"),
    ],
)
def test_viz_bad_input_is_one_line_and_exit_2(argv, message, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1


def test_viz_without_solara_says_which_extra_to_install(monkeypatch, capsys):
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(
        importlib.util, "find_spec", lambda name, *a: None if name == "solara" else real(name, *a)
    )
    assert main(["viz", "zero-sum"]) == 2
    assert "pip install -e '.[viz]'" in capsys.readouterr().err
