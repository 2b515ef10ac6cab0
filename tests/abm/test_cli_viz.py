"""`abm viz` as a process: refuses an address it cannot serve before printing one, prints
its address once the server answers, stops its server with itself (Ctrl-C, kill, even
SIGKILL: no server is left behind), and never reaches for an outside CDN."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import threading
import time
import urllib.error
import urllib.request

import psutil
import pytest

from abm.cli import main, viz_environment

pytest.importorskip("solara")
pytest.importorskip("solara_assets")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_a_port_in_use_exits_2_before_printing_an_address(capsys):
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        assert main(["viz", "zero-sum", "--port", str(port)]) == 2
    out, err = capsys.readouterr()
    assert "http://" not in out and err.count("\n") == 1
    assert f"--port {port} on --host '127.0.0.1' cannot be used: in use" in err


@pytest.mark.parametrize("host", ["no.such.host.invalid", "10.255.255.1"])
def test_a_bad_host_exits_2_with_one_line(capsys, host):
    assert main(["viz", "zero-sum", "--host", host, "--port", str(free_port())]) == 2
    out, err = capsys.readouterr()
    assert "http://" not in out and err.count("\n") == 1 and f"--host '{host}'" in err


def test_the_cdn_proxy_is_off():
    env = viz_environment()
    assert env["SOLARA_ASSETS_PROXY"] == "False"
    assert env["SOLARA_ASSETS_CDN"].startswith("/")  # served from the venv, not the internet


def get(url: str) -> tuple[int, float]:
    start = time.perf_counter()
    try:
        with urllib.request.urlopen(url, timeout=30) as r:
            code = r.status
    except urllib.error.HTTPError as exc:
        code = exc.code
    return code, time.perf_counter() - start


def test_sigterm_stops_the_server_and_unknown_cdn_paths_fail_at_once():
    port = free_port()
    proc = subprocess.Popen(
        [sys.executable, "-m", "abm.cli", "viz", "zero-sum", "--port", str(port)],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        base = f"http://127.0.0.1:{port}"
        deadline = time.monotonic() + 90
        while time.monotonic() < deadline:
            try:
                socket.create_connection(("127.0.0.1", port), timeout=1).close()
                break
            except OSError:
                time.sleep(0.3)
        page = urllib.request.urlopen(base + "/", timeout=30).read().decode()
        assert "/static/assets/cdn/" in page and "cdn.jsdelivr" not in page
        assert get(base + "/static/assets/cdn/requirejs@2.3.6/require.js")[0] == 200
        for path in ("/_solara/cdn/nosuch@1.0.0/x.js", "/static/assets/cdn/nosuch@1.0.0/x.js"):
            code, seconds = get(base + path)
            assert code == 404 and seconds < 2, (path, code, seconds)
        proc.send_signal(signal.SIGTERM)  # to `abm viz` alone: it passes it to its server
        proc.wait(timeout=20)
        with pytest.raises(OSError):
            socket.create_connection(("127.0.0.1", port), timeout=1).close()
    finally:
        if proc.poll() is None:
            proc.kill()


#: Seconds a server gets to start under load, and to stop.
START_TIMEOUT = 120
STOP_TIMEOUT = 30


def _start_viz(port: int) -> tuple[subprocess.Popen, list[str]]:
    """`abm viz zero-sum` in a session of its own (as a terminal runs it: Ctrl-C reaches its
    process group); its stdout lines are collected as they come."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "abm.cli", "viz", "zero-sum", "--port", str(port)],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    lines: list[str] = []

    def read() -> None:
        for line in iter(proc.stdout.readline, b""):
            lines.append(line.decode())

    threading.Thread(target=read, daemon=True).start()
    return proc, lines


def _address_line(proc: subprocess.Popen, lines: list[str], port: int) -> str:
    """Wait for the address; the moment it is printed, the port must answer."""
    deadline = time.monotonic() + START_TIMEOUT
    while not any(line.startswith("abm viz:") for line in lines):
        assert proc.poll() is None and time.monotonic() < deadline, lines
        time.sleep(0.01)
    socket.create_connection(("127.0.0.1", port), timeout=1).close()  # no retry: it answers
    return next(line for line in lines if line.startswith("abm viz:"))


def _stop(proc: subprocess.Popen, server: psutil.Process) -> None:
    for pid in (proc.pid, server.pid):
        try:
            os.killpg(pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass


def test_the_address_is_printed_once_the_server_answers_and_ctrl_c_stops_the_server():
    port = free_port()
    proc, lines = _start_viz(port)
    server = None
    try:
        line = _address_line(proc, lines, port)
        assert line.strip() == f"abm viz: zero-sum at http://127.0.0.1:{port}/ (Ctrl+C stops)"
        (server,) = psutil.Process(proc.pid).children()
        assert os.getpgid(server.pid) == server.pid != os.getpgid(proc.pid)  # its own group
        os.killpg(proc.pid, signal.SIGINT)  # Ctrl-C: the terminal signals abm viz's group
        assert proc.wait(timeout=STOP_TIMEOUT) == 128 + signal.SIGINT
        server.wait(timeout=STOP_TIMEOUT)  # psutil.TimeoutExpired if it were left behind
        with pytest.raises(OSError):
            socket.create_connection(("127.0.0.1", port), timeout=1).close()
        # one address, abm viz's: Solara's own "starting at" line came before it listened
        assert [line for line in lines if "http://" in line] == [line], lines
    finally:
        if server is not None:
            _stop(proc, server)
        proc.kill()


def test_killing_abm_viz_outright_stops_its_server_too():
    """SIGKILL cannot be passed on: the kernel tells the server (PR_SET_PDEATHSIG)."""
    port = free_port()
    proc, lines = _start_viz(port)
    server = None
    try:
        _address_line(proc, lines, port)
        (server,) = psutil.Process(proc.pid).children()
        proc.kill()
        proc.wait(timeout=STOP_TIMEOUT)
        server.wait(timeout=STOP_TIMEOUT)
        assert not psutil.pid_exists(server.pid) or server.status() == psutil.STATUS_ZOMBIE
    finally:
        if server is not None:
            _stop(proc, server)


#: A server that dies before it listens (its output first, as Solara's would be).
_DYING_SERVER = """
import sys
from abm import cli
cli.viz.viz_command = lambda app, host, port: [
    sys.executable, "-c",
    "print('Solara server is starting at http://x'); import sys; sys.exit('no such app')",
]
sys.exit(cli.main(["viz", "zero-sum", "--port", sys.argv[1]]))
"""


def test_a_server_that_dies_before_answering_is_one_line_and_exit_1():
    port = free_port()
    run = subprocess.run(
        [sys.executable, "-c", _DYING_SERVER, str(port)],
        capture_output=True,
        text=True,
        timeout=START_TIMEOUT,
    )
    assert run.returncode == 1
    assert "http" not in run.stdout  # no address: nothing answers there
    ours = [line for line in run.stderr.splitlines() if line.startswith("abm viz:")]
    assert ours == [
        f"abm viz: the server stopped before it served http://127.0.0.1:{port}/ "
        "(exit code 1; its output is above)"
    ], run.stderr
    assert "no such app" in run.stderr  # the server's own words, above ours


@pytest.mark.parametrize(
    "host", ["::ffff:127.0.0.1", "::ffff:7f00:1", "0:0:0:0:0:ffff:127.0.0.1", "::ffff:127.3.2.1"]
)
def test_ipv4_mapped_loopback_is_loopback(host, capsys):
    from abm.viz import exposure_warning, is_loopback

    assert is_loopback(host) and exposure_warning(host) is None
    assert main(["viz", "zero-sum", "--host", host, "--port", str(free_port()), "--dry-run"]) == 0
    assert "warning" not in capsys.readouterr().err


def test_ipv4_mapped_addresses_of_other_machines_are_not_loopback():
    from abm.viz import exposure_warning, is_loopback, page_address

    assert not is_loopback("::ffff:192.168.1.20") and not is_loopback("::ffff:0.0.0.0")
    assert "other machines can reach" in exposure_warning("::ffff:192.168.1.20")
    assert page_address("::1", 8765) == "http://[::1]:8765/"
