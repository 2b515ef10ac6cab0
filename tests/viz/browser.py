"""Serve a SolaraViz page on loopback and drive it in Debian's Chromium (Playwright).

Shared by the browser tests (tests/viz), the Step-latency benchmark (benchmarks/bench_viz.py)
and the README screenshots (scripts/viz_screenshot.py), so all three see the same browser.
"""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

CHROMIUM = Path(os.environ.get("ABM_CHROMIUM", "/usr/bin/chromium"))
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]
SERVER_START_TIMEOUT = 60  # seconds for the server to listen
#: The step counter: ours read "Step: 12", Mesa's own pages "Time: 12.0".
COUNTER = r"^(Step|Time): "
#: JS: the counter's number, or null before the page has rendered it.
READ_COUNTER = (
    "() => { for (const e of document.querySelectorAll('*')) {"
    " if (e.children.length == 0 && /^(Step|Time): /.test(e.textContent))"
    " return parseFloat(e.textContent.split(': ')[1]); } return null; }"
)


_SHOWS_BUTTON = "t => [...document.querySelectorAll('button')].some(b => b.innerText.includes(t))"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def abm_viz(scenario: str, port: int) -> list[str]:
    """The command serving one scenario's page."""
    return [sys.executable, "-m", "abm.cli", "viz", scenario, "--port", str(port)]


def solara_run(app: Path, port: int) -> list[str]:
    """The command serving any solara app file (e.g. Mesa's own examples)."""
    address = ["--host", "127.0.0.1", "--port", str(port)]
    return [sys.executable, "-m", "solara", "run", str(app), *address, "--no-open"]


@contextlib.contextmanager
def serve(
    cmd: list[str], port: int, log: Path | None = None, env: dict[str, str] | None = None
) -> Iterator[str]:
    """Run a server command in its own session; yield its address; always stop it."""
    with serve_process(cmd, port, log, env) as (url, _):
        yield url


@contextlib.contextmanager
def serve_process(
    cmd: list[str], port: int, log: Path | None = None, env: dict[str, str] | None = None
) -> Iterator[tuple[str, subprocess.Popen]]:
    """As :func:`serve`, yielding the address and the process ``cmd`` started (``abm viz``
    runs the server as its child: :func:`server_of`). ``env`` is added to this process's
    environment
    (which passes PYTHONPATH on, so the server imports the same ``abm``)."""
    out = open(log, "w") if log else subprocess.DEVNULL  # closed below
    environ = {**os.environ, **(env or {})}
    proc = subprocess.Popen(
        cmd, stdout=out, stderr=subprocess.STDOUT, start_new_session=True, env=environ
    )
    try:
        deadline = time.monotonic() + SERVER_START_TIMEOUT
        while True:
            with contextlib.suppress(OSError), socket.create_connection(("127.0.0.1", port), 0.5):
                break
            if proc.poll() is not None or time.monotonic() > deadline:
                tail = log.read_text()[-3000:] if log else ""
                raise RuntimeError(f"{' '.join(cmd)} did not start:\n{tail}")
            time.sleep(0.2)
        yield f"http://127.0.0.1:{port}/", proc
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=10)
        if log:
            out.close()


def server_of(proc: subprocess.Popen):
    """The serving process (psutil) of what :func:`serve_process` started: ``abm viz``'s
    child, or the process itself (``solara run``)."""
    import psutil

    root = psutil.Process(proc.pid)
    children = root.children()
    return children[0] if children else root


def launch(playwright):
    """Headless Debian Chromium with the flags every caller uses."""
    return playwright.chromium.launch(
        executable_path=str(CHROMIUM), args=CHROMIUM_ARGS, headless=True
    )


def counter(page) -> float | None:
    """The page's step counter as a number (None before it shows)."""
    return page.evaluate(READ_COUNTER)


def wait_for_counter(page, timeout: float = 60_000) -> float:
    page.wait_for_function(f"({READ_COUNTER})() !== null", timeout=timeout)
    return counter(page)


def click_step(page, timeout: float = 30_000) -> float:
    """Click Step and wait until the counter moves; return the seconds that took."""
    before = counter(page)
    start = time.perf_counter()
    page.get_by_role("button", name="Step").click()
    page.wait_for_function(
        f"t => {{ const v = ({READ_COUNTER})(); return v !== null && v > t; }}",
        arg=before,
        timeout=timeout,
        polling="raf",
    )
    return time.perf_counter() - start


def pause(page, timeout: float = 90_000) -> None:
    """Click the pause button from the page's own script (while playing, the page repaints
    so often that Playwright's wait for a stable, hit-testable button can time out), once:
    a second click would start Play again. Under load the page's repaints queue ahead of
    the button's (CI met a 30 s wait), hence the long wait."""
    page.evaluate(
        "() => [...document.querySelectorAll('button')].find(b => b.innerText.includes('❚❚'))"
        ".click()"
    )
    page.wait_for_function(_SHOWS_BUTTON, arg="▶", timeout=timeout)


def play(page, attempts: int = 3) -> None:
    """Click Play and wait until the page shows it playing (the pause button); a click that
    lands while the page is still repainting its last Step is tried again."""
    for _ in range(attempts):
        page.get_by_role("button", name="▶").click()
        try:
            page.wait_for_function(_SHOWS_BUTTON, arg="❚❚", timeout=10_000)
            return
        except Exception:
            continue
    raise RuntimeError(f"Play did not start after {attempts} clicks")
