"""`abm viz` as a process: refuses an address it cannot serve before printing one, is
the server itself (any signal stops it), and never reaches for an outside CDN."""

from __future__ import annotations

import signal
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.request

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
        proc.send_signal(signal.SIGTERM)  # to `abm viz` itself: the server is this process
        proc.wait(timeout=20)
        with pytest.raises(OSError):
            socket.create_connection(("127.0.0.1", port), timeout=1).close()
    finally:
        if proc.poll() is None:
            proc.kill()
