"""`abm viz` under many connections: sessions whose connection dropped are culled, and the
server's memory stays flat however many come and go (Solara's default kept each one 24 h:
350 -> 458 MB after 390 connections).

The server runs with a 1 s cull timeout (Solara's SOLARA_KERNEL_CULL_TIMEOUT, which
`abm viz` passes on) so the test waits seconds, not minutes; every request goes to 127.0.0.1.
"""

from __future__ import annotations

import itertools
import json
import statistics
import time
import urllib.request
import uuid

from browser import abm_viz, free_port, serve_process, server_of, wait_for_counter
from test_apps import RENDER_TIMEOUT, browser

__all__ = ["browser"]  # the fixture, imported for pytest

#: Dropped connections per round: raw websockets (a kernel each) and real page loads (a
#: kernel, a model and its figures each), closed without the page's unload beacon.
SOCKETS_PER_ROUND = 30
PAGES_PER_ROUND = 2
#: Growth of the server's memory allowed from one round to the next (the median of the
#: measured rounds' growths), after a first round that warms the server up (measured ~2 MB;
#: ~14 MB every round with glibc's default malloc arenas, more with Solara's 24 h cull
#: timeout). A leak grows every round; a one-off allocation (a cache filled once: 21 MB in
#: one round of a CI run, 4 MB in the one before it) moves one growth, not the median.
RSS_GROWTH_MB = 8
#: Rounds measured after the warm-up (their growths: one fewer).
ROUNDS = 4
CULL_WAIT = 30  # s for the server to cull every dropped session


def _kernels(url: str) -> dict:
    with urllib.request.urlopen(f"{url}resourcez", timeout=10) as response:
        return json.load(response)["kernels"]


def _drop_websockets(port: int, n: int) -> None:
    """Open n kernel websockets as a page does and drop each (no close beacon)."""
    from websockets.sync.client import connect  # sync: Playwright's loop holds this thread

    for _ in range(n):
        address = (
            f"ws://127.0.0.1:{port}/jupyter/api/kernels/{uuid.uuid4()}/channels"
            f"?session_id={uuid.uuid4()}"
        )
        with connect(address, open_timeout=20):
            time.sleep(0.01)


def _wait_culled(url: str) -> dict:
    deadline = time.monotonic() + CULL_WAIT
    while (kernels := _kernels(url))["total"] and time.monotonic() < deadline:
        time.sleep(0.5)
    return kernels


def test_dropped_sessions_are_culled_and_memory_stays_flat(browser, tmp_path):
    port = free_port()
    env = {"SOLARA_KERNEL_CULL_TIMEOUT": "1s"}  # MALLOC_ARENA_MAX: abm viz's own
    with serve_process(abm_viz("tracking", port), port, tmp_path / "server.log", env) as (
        url,
        proc,
    ):
        server = server_of(proc)  # abm viz's child
        assert server.pid != proc.pid
        rss = []
        for _ in range(1 + ROUNDS):  # warm-up, then the rounds measured
            for _ in range(PAGES_PER_ROUND):
                page = browser.new_page()
                page.goto(url)
                wait_for_counter(page, RENDER_TIMEOUT)
                page.close(run_before_unload=False)  # a dropped tab: no unload beacon
            _drop_websockets(port, SOCKETS_PER_ROUND)
            assert _kernels(url)["total"] > 0, "no session was opened"
            kernels = _wait_culled(url)
            assert kernels["total"] == 0, f"sessions not culled after {CULL_WAIT} s: {kernels}"
            time.sleep(1)  # Solara's collection after a close
            rss.append(server.memory_info().rss / 2**20)
    # the first round warms the server up (imports, compiled kernels, fonts)
    median = statistics.median(b - a for a, b in itertools.pairwise(rss[1:]))
    assert median <= RSS_GROWTH_MB, f"server RSS after each round (MB): {rss}"
    assert proc.returncode is not None  # stopped


def test_the_installed_solara_reads_the_cull_timeout_abm_viz_passes(monkeypatch):
    """The setting's name and format as the installed Solara reads them."""
    import subprocess
    import sys

    from abm.cli import viz_environment
    from abm.viz import CULL_TIMEOUT, CULL_TIMEOUT_VARIABLE

    monkeypatch.delenv(CULL_TIMEOUT_VARIABLE, raising=False)
    code = "import solara.server.settings as s; print(s.kernel.cull_timeout)"
    run = [sys.executable, "-c", code]
    out = subprocess.run(run, env=viz_environment(), capture_output=True, text=True, check=True)
    assert out.stdout.strip() == CULL_TIMEOUT
