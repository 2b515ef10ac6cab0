"""Browser speed of the scenario pages and of the generic page (abm/pages/viz_page.py: foraging,
and tests/viz/user_scenarios.py's grid, continuous and network scenarios served as
``module:Class``) against Mesa's own wolf_sheep page, in one run.

Run: .venv/bin/python benchmarks/bench_viz.py [--clicks 15] [--play-seconds 6]

For each page: the seconds from a Step click until the step counter changes (median of
``--clicks`` clicks, after two warm-up clicks), and, on tracking, the rendered steps per
second while playing (distinct counter values the browser painted, per second). Headless
Debian Chromium via Playwright, the browser tests' flags, 1400x1000.
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
import time
from pathlib import Path

from playwright.sync_api import sync_playwright

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "viz"))

import mesa  # noqa: E402
from browser import (  # noqa: E402
    abm_viz,
    click_step,
    free_port,
    launch,
    pause,
    play,
    serve,
    solara_run,
    wait_for_counter,
)

USER_SCENARIOS = ROOT / "tests" / "viz"  # user_scenarios.py: registered nowhere
WOLF_SHEEP = Path(mesa.__file__).parent / "examples" / "advanced" / "wolf_sheep" / "app.py"
PAGES = {
    "wolf_sheep (Mesa)": lambda port: solara_run(WOLF_SHEEP, port),
    "zero-sum": lambda port: abm_viz("zero-sum", port),
    "leaving-room": lambda port: abm_viz("leaving-room", port),
    "tracking": lambda port: abm_viz("tracking", port),
    "foraging (generic)": lambda port: abm_viz("foraging", port),
    "grid (generic)": lambda port: abm_viz("user_scenarios:GridForagers", port),
    "network (generic)": lambda port: abm_viz("user_scenarios:NetworkDilemma", port),
}
#: The user scenarios' module is importable by the server (as from the user's own folder).
_PATHS = (str(USER_SCENARIOS), os.environ.get("PYTHONPATH"))
ENV = {"PYTHONPATH": os.pathsep.join(p for p in _PATHS if p)}
#: JS: distinct counter values painted during `ms` milliseconds.
_COUNT_FRAMES = """ms => new Promise(done => {
  const seen = new Set(); const end = performance.now() + ms;
  const read = () => { for (const e of document.querySelectorAll('*')) {
    if (e.children.length == 0 && /^(Step|Time): /.test(e.textContent)) return e.textContent; } };
  const tick = () => { seen.add(read()); performance.now() < end
    ? requestAnimationFrame(tick) : done(seen.size - 1); };
  requestAnimationFrame(tick); })"""


def measure(browser, name: str, clicks: int, play_seconds: float) -> dict:
    port = free_port()
    with serve(PAGES[name](port), port, env=ENV) as url:
        page = browser.new_page(viewport={"width": 1400, "height": 1000})
        page.goto(url)
        wait_for_counter(page)
        page.wait_for_function("document.images.length > 0", timeout=60_000)
        for _ in range(2):
            click_step(page)
        steps = [click_step(page) for _ in range(clicks)]
        row = {"page": name, "step_median_s": statistics.median(steps)}
        if play_seconds:
            play(page)
            start = time.perf_counter()
            frames = page.evaluate(_COUNT_FRAMES, play_seconds * 1000)
            row["play_rendered_steps_per_s"] = frames / (time.perf_counter() - start)
            pause(page)
        page.close()
    print(f"  measured {row}", file=sys.stderr, flush=True)
    return row


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--clicks", type=int, default=15)
    parser.add_argument("--play-seconds", type=float, default=6.0)
    parser.add_argument("--pages", nargs="+", default=list(PAGES), choices=list(PAGES))
    parser.add_argument("--repeat", type=int, default=1, help="rounds over all pages")
    args = parser.parse_args()
    names = ["wolf_sheep (Mesa)", *(n for n in args.pages if n != "wolf_sheep (Mesa)")]
    ratios: dict[str, list[float]] = {name: [] for name in names}
    with sync_playwright() as p:
        browser = launch(p)
        for round_ in range(args.repeat):
            rows = [measure(browser, name, args.clicks, args.play_seconds) for name in names]
            base = rows[0]["step_median_s"]
            print(f"round {round_ + 1} of {args.repeat}")
            print(f"{'page':<22} {'Step (s, median)':>17} {'x wolf_sheep':>13}", end=" ")
            print(f"{'Play (steps/s)':>15}")
            for row in rows:
                ratio = row["step_median_s"] / base
                ratios[row["page"]].append(ratio)
                play = row.get("play_rendered_steps_per_s", math.nan)
                print(
                    f"{row['page']:<22} {row['step_median_s']:>17.3f} {ratio:>13.2f} {play:>15.1f}",
                    flush=True,
                )
        browser.close()
    if args.repeat > 1:
        print("median over rounds of Step / wolf_sheep's Step in the same round:")
        for name, values in ratios.items():
            print(f"{name:<22} {statistics.median(values):>6.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
