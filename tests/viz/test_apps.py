"""The SolaraViz apps, used the way a person uses them: in a real headless Chromium.

Each test starts ``abm viz <scenario>`` on a free loopback port, loads the page, waits for
the model to render, clicks Step, checks that the time counter and a plotted value move,
clicks Reset, and fails on any browser console error. A screenshot lands in tmp_path.
"""

from __future__ import annotations

import contextlib
import os
import re
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from abm.scenarios import scenario_names

MODELS = Path(__file__).resolve().parents[2] / "models"
CHROMIUM = Path(os.environ.get("ABM_CHROMIUM", "/usr/bin/chromium"))
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]
SERVER_START_TIMEOUT = 60  # seconds for `abm viz` to listen
RENDER_TIMEOUT = 60_000  # ms for the page's first render over the websocket
STEP_TIMEOUT = 30_000  # ms for one Step to show

#: package under models/ -> scenario (entry-point) name
APPS = {
    "zero_sum": "zero-sum",
    "leaving_room": "leaving-room",
    "tracking": "tracking",
}


def _require(condition: bool, reason: str) -> None:
    """Skip in a dev environment, fail in CI (CI=true): there the browser must be present."""
    if condition:
        return
    if os.environ.get("CI") == "true":
        pytest.fail(f"browser tests cannot run in CI: {reason}")
    pytest.skip(reason)


@pytest.fixture(scope="module")
def browser():
    _require(CHROMIUM.exists(), f"{CHROMIUM} not found (apt-get install chromium)")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:  # pragma: no cover - the viz extra installs it
        _require(False, "playwright not installed (pip install -e '.[viz]')")
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=str(CHROMIUM), args=CHROMIUM_ARGS, headless=True)
        yield b
        b.close()


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextlib.contextmanager
def serve(scenario: str, log: Path) -> Iterator[str]:
    """Run ``abm viz`` on a free loopback port; yield its address; always stop it."""
    port = _free_port()
    cmd = [sys.executable, "-m", "abm.cli", "viz", scenario, "--port", str(port)]
    with open(log, "w") as out:
        proc = subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT, start_new_session=True)
    try:
        deadline = time.monotonic() + SERVER_START_TIMEOUT
        while True:
            with contextlib.suppress(OSError), socket.create_connection(("127.0.0.1", port), 0.5):
                break
            if proc.poll() is not None or time.monotonic() > deadline:
                pytest.fail(f"`abm viz {scenario}` did not start:\n{log.read_text()[-3000:]}")
            time.sleep(0.2)
        url = f"http://127.0.0.1:{port}/"
        assert f"at {url}" in log.read_text(), "abm viz must print the address it serves"
        yield url
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=10)


def _time(page) -> float:
    text = page.get_by_text(re.compile(r"^Time: ")).inner_text()
    return float(text.removeprefix("Time: "))


def _plots(page) -> list[str]:
    """The plotted images (matplotlib figures arrive as PNG data URLs)."""
    return page.locator("img").evaluate_all("els => els.map(e => e.src)")


def _summary(page) -> str:
    return page.locator(".abm-summary").inner_text()


@pytest.mark.parametrize("package", list(APPS))
def test_app_steps_and_resets_in_a_real_browser(browser, package, tmp_path):
    scenario = APPS[package]
    assert (MODELS / package / "app.py").is_file(), f"models/{package}/app.py is missing"
    assert scenario in scenario_names(), f"scenario {scenario!r} is not registered"
    with serve(scenario, tmp_path / "server.log") as url:
        page = browser.new_page(viewport={"width": 1400, "height": 1000})
        problems: list[str] = []
        page.on("console", lambda m: problems.append(m.text) if m.type == "error" else None)
        page.on("pageerror", lambda e: problems.append(f"page error: {e}"))
        # Offline: nothing may be fetched from anywhere but the app's own server.
        local = (url, f"blob:{url}", "data:")
        page.on("request", lambda r: None if r.url.startswith(local) else problems.append(r.url))
        page.on("requestfailed", lambda r: problems.append(f"failed: {r.url}"))
        page.on(
            "response",
            lambda r: problems.append(f"{r.status}: {r.url}") if r.status >= 400 else None,
        )
        try:
            page.goto(url)
            page.get_by_text(re.compile(r"^Time: ")).wait_for(timeout=RENDER_TIMEOUT)
            page.locator(".abm-summary").wait_for(timeout=RENDER_TIMEOUT)
            page.wait_for_function("document.images.length > 0", timeout=RENDER_TIMEOUT)
            assert _time(page) == 0
            plots0, summary0 = _plots(page), _summary(page)

            step = page.get_by_role("button", name="Step")
            times = []
            for _ in range(3):
                before = _time(page)
                step.click()
                page.wait_for_function(
                    "t => [...document.querySelectorAll('*')].some(e => e.children.length == 0"
                    " && /^Time: /.test(e.textContent) && parseFloat(e.textContent.slice(6)) > t)",
                    arg=before,
                    timeout=STEP_TIMEOUT,
                )
                times.append(_time(page))
            assert times == sorted(times) and times[0] > 0, times
            page.wait_for_function(
                "old => [...document.images].map(e => e.src).join() !== old",
                arg=",".join(plots0),
                timeout=STEP_TIMEOUT,
            )
            assert _summary(page) != summary0
            page.screenshot(path=tmp_path / f"{package}.png", full_page=True)

            page.get_by_role("button", name="Reset").click()
            page.get_by_text(re.compile(r"^Time: 0(\.0)?$")).wait_for(timeout=STEP_TIMEOUT)
            page.wait_for_function(
                "old => document.querySelector('.abm-summary').innerText === old",
                arg=summary0,
                timeout=STEP_TIMEOUT,
            )
        finally:
            page.screenshot(path=tmp_path / f"{package}-last.png", full_page=True)
            page.close()
    assert not problems, f"console errors, failed or outside requests: {problems}"


def test_each_browser_tab_gets_its_own_model(browser, tmp_path):
    """Stepping in one tab leaves another tab's model where it was."""
    with serve("zero-sum", tmp_path / "server.log") as url:
        first, second = browser.new_page(), browser.new_page()
        try:
            for page in (first, second):
                page.goto(url)
                page.get_by_text(re.compile(r"^Time: ")).wait_for(timeout=RENDER_TIMEOUT)
            first.get_by_role("button", name="Step").click()
            first.get_by_text(re.compile(r"^Time: [1-9]")).wait_for(timeout=STEP_TIMEOUT)
            second.reload()
            second.get_by_text(re.compile(r"^Time: ")).wait_for(timeout=RENDER_TIMEOUT)
            assert _time(first) > 0
            assert _time(second) == 0
        finally:
            first.close()
            second.close()
