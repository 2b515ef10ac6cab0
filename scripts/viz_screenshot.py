"""Screenshot a scenario's browser page after a few Steps (the pictures of docs/guide/viz.md).

Usage: .venv/bin/python scripts/viz_screenshot.py zero-sum docs/viz-zero-sum.png [--steps 8]

Starts ``abm viz`` on a free loopback port and drives Debian's Chromium with Playwright,
with the browser tests' flags (tests/viz/browser.py).
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from playwright.sync_api import sync_playwright

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "viz"))

from browser import abm_viz, click_step, free_port, launch, serve, wait_for_counter


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenario")
    parser.add_argument("out")
    parser.add_argument("--steps", type=int, default=8, help="Step clicks before the shot")
    parser.add_argument("--width", type=int, default=1400)
    parser.add_argument("--height", type=int, default=1000)
    parser.add_argument("--full-page", action="store_true", help="the whole page, scrolled")
    args = parser.parse_args()

    port = free_port()
    # tests/viz/user_scenarios.py's models can be shot too (user_scenarios:NetworkDilemma)
    paths = (sys.path[0], os.environ.get("PYTHONPATH"))
    env = {"PYTHONPATH": os.pathsep.join(p for p in paths if p)}
    with serve(abm_viz(args.scenario, port), port, env=env), sync_playwright() as p:
        browser = launch(p)
        page = browser.new_page(viewport={"width": args.width, "height": args.height})
        page.goto(f"http://127.0.0.1:{port}/")
        wait_for_counter(page)
        page.wait_for_function("document.images.length > 0", timeout=60_000)
        for _ in range(args.steps):
            click_step(page)
        page.wait_for_timeout(500)
        page.screenshot(path=args.out, full_page=args.full_page)
        browser.close()
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
