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


def test_viz_culls_abandoned_sessions_after_a_short_timeout(monkeypatch):
    """Solara keeps a dropped session's kernel 24 h by default; `abm viz` a few minutes,
    and Solara's own variable still overrides it."""
    from solara.util import parse_timedelta

    from abm.cli import viz_environment
    from abm.viz import CULL_TIMEOUT, CULL_TIMEOUT_VARIABLE

    monkeypatch.delenv(CULL_TIMEOUT_VARIABLE, raising=False)
    assert viz_environment()[CULL_TIMEOUT_VARIABLE] == CULL_TIMEOUT
    assert 30 <= parse_timedelta(CULL_TIMEOUT) <= 600
    monkeypatch.setenv(CULL_TIMEOUT_VARIABLE, "3s")
    assert viz_environment()[CULL_TIMEOUT_VARIABLE] == "3s"


@pytest.mark.parametrize("host", ["0.0.0.0", "::"])
def test_viz_warns_in_one_line_before_binding_every_interface(host, capsys):
    """Checked with --dry-run: the address is bound for a moment (no traffic), not served."""
    import socket

    from browser import free_port

    if host == "::" and not socket.has_ipv6:
        pytest.skip("no IPv6 here")
    code = main(["viz", "zero-sum", "--host", host, "--port", str(free_port()), "--dry-run"])
    out, err = capsys.readouterr()
    if code == 2 and "cannot be used" in err:
        pytest.skip(f"{host} cannot be bound here: {err.strip()}")
    assert code == 0
    warning = [line for line in err.splitlines() if "warning" in line]
    assert len(warning) == 1, err
    assert f"--host {host}" in warning[0] and "every network interface" in warning[0]
    assert "--host 127.0.0.1" in warning[0]
    assert "solara" in out  # the command, printed by --dry-run


@pytest.mark.parametrize("host", ["127.0.0.1", "localhost", "::1"])
def test_viz_says_nothing_on_loopback(host, capsys):
    from browser import free_port

    from abm.viz import exposure_warning, is_loopback

    assert is_loopback(host) and exposure_warning(host) is None
    code = main(["viz", "zero-sum", "--host", host, "--port", str(free_port()), "--dry-run"])
    err = capsys.readouterr().err
    if code == 2 and "cannot be used" in err:
        pytest.skip(f"{host} cannot be bound here: {err.strip()}")
    assert code == 0 and "warning" not in err


def test_a_lan_address_is_not_loopback():
    from abm.viz import exposure_warning, is_loopback

    assert not is_loopback("192.168.1.20") and not is_loopback("0.0.0.0")
    assert "192.168.1.20, an address other machines can reach" in exposure_warning("192.168.1.20")
