"""Screenshot a scenario's browser page after a few Steps (the README's pictures).

Usage: .venv/bin/python scripts/viz_screenshot.py zero-sum docs/viz-zero-sum.png [--steps 8]

Starts ``abm viz`` on a free loopback port and drives Debian's Chromium with Playwright.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import re
import signal
import socket
import subprocess
import sys
import time

from playwright.sync_api import sync_playwright

CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenario")
    parser.add_argument("out")
    parser.add_argument("--steps", type=int, default=8, help="Step clicks before the shot")
    parser.add_argument("--chromium", default="/usr/bin/chromium")
    args = parser.parse_args()

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    cmd = [sys.executable, "-m", "abm.cli", "viz", args.scenario, "--port", str(port)]
    server = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, start_new_session=True)
    try:
        deadline = time.monotonic() + 60
        while True:
            with contextlib.suppress(OSError), socket.create_connection(("127.0.0.1", port), 0.5):
                break
            if server.poll() is not None or time.monotonic() > deadline:
                raise SystemExit(f"abm viz {args.scenario} did not start")
            time.sleep(0.2)
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=args.chromium, args=CHROMIUM_ARGS)
            page = browser.new_page(viewport={"width": 1400, "height": 1000})
            page.goto(f"http://127.0.0.1:{port}/")
            time_text = page.get_by_text(re.compile(r"^Time: "))
            time_text.wait_for(timeout=60_000)
            for _ in range(args.steps):
                before = time_text.inner_text()
                page.get_by_role("button", name="Step").click()
                page.wait_for_function(
                    "old => [...document.querySelectorAll('*')].some(e => e.children.length == 0"
                    " && /^Time: /.test(e.textContent) && e.textContent !== old)",
                    arg=before,
                )
            page.wait_for_timeout(500)
            page.screenshot(path=args.out)
            browser.close()
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(server.pid, signal.SIGTERM)
        server.wait(timeout=10)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
