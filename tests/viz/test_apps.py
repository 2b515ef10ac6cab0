"""The SolaraViz apps, used the way a person uses them: in a real headless Chromium.

Each page test starts ``abm viz <scenario>`` on a free loopback port, loads the page at
1400x1000, waits for the model to render, checks what a user must see (the summary on
screen, every parameter's value, no figure cropped), clicks Step, checks that the integer
step counter and a plotted image move, clicks Reset, then re-checks the layout at 1280x800,
and fails on any browser console error or outside request. Screenshots land in tmp_path.
"""

from __future__ import annotations

import contextlib
import os
import re

import pytest
from browser import (
    CHROMIUM,
    READ_COUNTER,
    abm_viz,
    click_step,
    counter,
    free_port,
    launch,
    pause,
    play,
    serve,
    wait_for_counter,
)

from abm.scenarios import scenario_names

RENDER_TIMEOUT = 60_000  # ms for the page's first render over the websocket
STEP_TIMEOUT = 30_000  # ms for one Step to show
VIEWPORTS = ({"width": 1400, "height": 1000}, {"width": 1280, "height": 800})

#: scenario -> texts the sidebar must show with the parameters' default values
APPS = {
    "zero-sum": ["Learning rate eta (eq. 5): 0.1", "Iterations: 5000", "Changes apply on Reset"],
    "leaving-room": ["Games: 100", "Learning rate eta (line 13): 0.01", "every other robot"],
    "tracking": ["Robots: 20", "Fixed courageous robots: 0", "P(shot) factor f = 0.01"],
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
        b = launch(p)
        yield b
        b.close()


def _watch(page, url: str) -> list[str]:
    """Collect console errors, page errors, failed and outside requests."""
    problems: list[str] = []
    page.on("console", lambda m: problems.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: problems.append(f"page error: {e}"))
    local = (url, f"blob:{url}", "data:")
    page.on("request", lambda r: None if r.url.startswith(local) else problems.append(r.url))
    page.on("requestfailed", lambda r: problems.append(f"failed: {r.url}"))
    page.on(
        "response", lambda r: problems.append(f"{r.status}: {r.url}") if r.status >= 400 else None
    )
    return problems


@contextlib.contextmanager
def opened_page(browser, scenario: str, tmp_path, shot: str):
    """``abm viz scenario`` on a free port, loaded at 1400x1000 until its step counter shows.
    Yields the page and the list of its console errors and outside requests; always takes
    the screenshot ``tmp_path / shot`` and closes the page."""
    port = free_port()
    with serve(abm_viz(scenario, port), port, tmp_path / "server.log") as url:
        page = browser.new_page(viewport=VIEWPORTS[0])
        problems = _watch(page, url)
        try:
            page.goto(url)
            wait_for_counter(page, RENDER_TIMEOUT)
            yield page, problems
        finally:
            page.screenshot(path=tmp_path / shot, full_page=True)
            page.close()


def _plots(page) -> list[str]:
    """The plotted images (PNG blobs)."""
    return page.locator("img").evaluate_all("els => els.map(e => e.src)")


def _summary(page) -> str:
    return page.locator(".abm-summary").inner_text()


#: JS: every image's box, its visible width (after the clipping of all its ancestors)
#: and its natural width.
_IMAGE_BOXES = """() => [...document.images].map(img => {
  const r = img.getBoundingClientRect(); let right = Math.min(r.right, innerWidth);
  for (let e = img.parentElement; e; e = e.parentElement) {
    const s = getComputedStyle(e);
    if (s.overflowX !== 'visible') right = Math.min(right, e.getBoundingClientRect().right);
  }
  return {left: r.left, right: r.right, visible_right: right, width: r.width,
          natural: img.naturalWidth};
})"""


#: JS: for every figure, scrolled to the top, middle and bottom of the view in turn, the
#: elements drawn over the part of it on screen: any fixed or absolutely placed element
#: (Solara's "This website runs on Solara" banner sat on a chart's corner at 1280x800;
#: a SolaraViz grid cell ran over the figure above it) whose box meets it, and whatever
#: the browser hits at a grid of points on it instead of the figure.
_COVERING = """() => {
  const found = [];
  const scrolled = [...document.querySelectorAll('*')].filter(e => e.scrollTop || e.scrollLeft)
    .map(e => [e, e.scrollTop, e.scrollLeft]);
  const placed = [...document.querySelectorAll('*')].filter(e => {
    const s = getComputedStyle(e), r = e.getBoundingClientRect();
    return ['fixed', 'absolute', 'sticky'].includes(s.position) && r.width * r.height > 0
      && s.visibility !== 'hidden' && parseFloat(s.opacity) > 0
      && !(e.classList.contains('v-overlay') && !e.classList.contains('v-overlay--active'));
  });
  const name = e => `${e.tagName}.${String(e.className).slice(0, 60)} ${e.innerText.slice(0, 40)}`;
  for (const [i, img] of [...document.images].entries()) {
    for (const block of ['start', 'center', 'end']) {
      img.scrollIntoView({block, inline: 'nearest'});
      const r = img.getBoundingClientRect();
      let [x0, y0, x1, y1] = [Math.max(r.left, 0), Math.max(r.top, 0),
                              Math.min(r.right, innerWidth), Math.min(r.bottom, innerHeight)];
      for (let e = img.parentElement; e; e = e.parentElement) {
        if (getComputedStyle(e).overflow === 'visible') continue;
        const q = e.getBoundingClientRect();
        [x0, y0, x1, y1] = [Math.max(x0, q.left), Math.max(y0, q.top),
                            Math.min(x1, q.right), Math.min(y1, q.bottom)];
      }
      if (x1 - x0 < 2 || y1 - y0 < 2) continue;
      for (const e of placed) {
        if (e.contains(img)) continue;
        const q = e.getBoundingClientRect();
        if (q.left < x1 - 1 && x0 < q.right - 1 && q.top < y1 - 1 && y0 < q.bottom - 1)
          found.push(`figure ${i} (${block}) under ${name(e)} at ${[q.left, q.top]}`);
      }
      for (let a = 0.02; a < 1; a += 0.16) for (let b = 0.02; b < 1; b += 0.16) {
        const x = x0 + a * (x1 - x0), y = y0 + b * (y1 - y0), hit = document.elementFromPoint(x, y);
        if (hit && hit !== img && !img.contains(hit))
          found.push(`figure ${i} (${block}) at ${[x, y]} under ${name(hit)}`);
      }
    }
  }
  for (const [e, top, left] of scrolled) [e.scrollTop, e.scrollLeft] = [top, left];
  for (const e of document.querySelectorAll('*'))
    if (e.scrollTop && !scrolled.some(([s]) => s === e)) e.scrollTop = 0;
  return [...new Set(found)];
}"""


def check_nothing_covers_a_figure(page) -> None:
    """No element is drawn over any figure, wherever the figures are scrolled to (the
    page's scroll is put back afterwards)."""
    covered = page.evaluate(_COVERING)
    assert not covered, f"at {page.viewport_size}: " + "\n".join(covered[:10])


def _check_layout(page) -> None:
    """The summary is on screen without scrolling; no figure is cropped or overflows."""
    box = page.locator(".abm-summary").bounding_box()
    viewport = page.viewport_size
    assert box is not None and box["y"] >= 0, box
    assert box["y"] + box["height"] <= viewport["height"], (box, viewport)
    boxes = page.evaluate(_IMAGE_BOXES)
    assert boxes, "no figure on the page"
    for b in boxes:
        assert b["right"] <= b["visible_right"] + 1, f"figure cropped at the right: {b}"
        assert b["left"] >= 0, b
        # shrunk to fit is fine; shrunk to a thumbnail is not
        assert b["width"] >= 0.6 * min(b["natural"], viewport["width"] - 400), b
    check_nothing_covers_a_figure(page)


@pytest.mark.parametrize("scenario", list(APPS))
def test_app_steps_and_resets_in_a_real_browser(browser, scenario, tmp_path):
    assert scenario in scenario_names(), f"scenario {scenario!r} is not registered"
    with opened_page(browser, scenario, tmp_path, f"{scenario}-last.png") as (page, problems):
        assert counter(page) == 0
        page.locator(".abm-summary").wait_for(timeout=RENDER_TIMEOUT)
        page.wait_for_function("document.images.length > 0", timeout=RENDER_TIMEOUT)
        page.get_by_text(re.compile(r"^Step: 0$")).wait_for()  # an integer, not "0.0"
        sidebar = page.locator(".v-navigation-drawer").inner_text()
        for text in APPS[scenario]:
            assert text in sidebar, f"{text!r} not shown in the sidebar:\n{sidebar}"
        assert "Page 0" not in page.inner_text("body")
        _check_layout(page)
        plots0, summary0 = _plots(page), _summary(page)

        times = []
        for _ in range(3):
            click_step(page, STEP_TIMEOUT)
            times.append(counter(page))
        assert times == sorted(times) and times[0] > 0, times
        assert all(t == int(t) for t in times), times
        page.wait_for_function(
            "old => [...document.images].map(e => e.src).join() !== old",
            arg=",".join(plots0),
            timeout=STEP_TIMEOUT,
        )
        assert _summary(page) != summary0

        play(page)  # the counter runs on
        page.wait_for_function(
            f"t => {{ const v = ({READ_COUNTER})(); return v !== null && v >= t; }}",
            arg=times[-1] + 3,
            timeout=STEP_TIMEOUT,
        )
        pause(page)
        page.screenshot(path=tmp_path / f"{scenario}.png", full_page=True)

        page.get_by_role("button", name="Reset").click()
        page.get_by_text(re.compile(r"^Step: 0$")).wait_for(timeout=STEP_TIMEOUT)
        page.wait_for_function(
            "old => document.querySelector('.abm-summary').innerText === old",
            arg=summary0,
            timeout=STEP_TIMEOUT,
        )
        page.set_viewport_size(VIEWPORTS[1])
        page.wait_for_timeout(300)
        _check_layout(page)
    assert not problems, f"console errors, failed or outside requests: {problems}"


def test_finished_state_is_shown_and_step_stops(browser, tmp_path):
    """Zero-sum at its fewest iterations: played out, the page says so."""
    with opened_page(browser, "zero-sum", tmp_path, "finished.png") as (page, _):
        page.get_by_role("slider", name="Iterations: 5000").focus()
        page.keyboard.press("Home")
        page.get_by_text("Iterations: 100", exact=True).wait_for(timeout=STEP_TIMEOUT)
        page.get_by_role("button", name="Reset").click()
        page.get_by_text("Step: 0", exact=True).wait_for(timeout=STEP_TIMEOUT)
        for _ in range(4):  # render interval 25: 4 clicks play the 100 iterations
            click_step(page, STEP_TIMEOUT)
        page.locator(".abm-finished").first.wait_for(timeout=STEP_TIMEOUT)
        # the step counter shows the finished state at once, the summary when it next
        # renders (a separate component): wait for the summary's own
        page.locator(".abm-summary .abm-finished").wait_for(timeout=STEP_TIMEOUT)
        assert "All 100 iterations played" in _summary(page)
        assert page.get_by_role("button", name="Step").is_disabled()


def test_play_stops_at_the_end_when_the_render_interval_does_not_divide_the_run(browser, tmp_path):
    """Zero-sum, 100 iterations, render interval 30 (30 + 30 + 30 + 10): Play runs to the
    end and the counter reads exactly 100, not 120 (Mesa's controller plays whole batches)."""
    with opened_page(browser, "zero-sum", tmp_path, "played-out.png") as (page, problems):
        page.get_by_role("slider", name="Iterations: 5000").focus()
        page.keyboard.press("Home")
        page.get_by_text("Iterations: 100", exact=True).wait_for(timeout=STEP_TIMEOUT)
        render = page.get_by_role("slider", name="Render interval: 25 steps")
        render.focus()
        for _ in range(5):
            page.keyboard.press("ArrowRight")
        page.get_by_text("Render interval: 30 steps", exact=True).wait_for(timeout=STEP_TIMEOUT)
        page.get_by_role("button", name="Reset").click()
        page.get_by_text("Step: 0", exact=True).wait_for(timeout=STEP_TIMEOUT)
        play(page)
        page.locator(".abm-finished").first.wait_for(timeout=60_000)
        page.wait_for_function(_SHOWS_PLAY, timeout=STEP_TIMEOUT)  # Play again, disabled
        page.wait_for_timeout(1_000)  # a batch more, if the loop were to take one
        assert counter(page) == 100
        assert "Iteration 100 of 100" in _summary(page)
        assert page.get_by_role("button", name="▶").is_disabled()
        assert page.get_by_role("button", name="Step").is_disabled()
    assert not problems, f"console errors, failed or outside requests: {problems}"


#: JS: the Play button is back (the run has ended or is paused).
_SHOWS_PLAY = "() => [...document.querySelectorAll('button')].some(b => b.innerText.includes('▶'))"


def test_picking_a_robot_shows_its_traits(browser, tmp_path):
    """Tracking: another robot picked, the trait chart (the page's Figure 4) changes."""
    with opened_page(browser, "tracking", tmp_path, "picked.png") as (page, _):
        for _ in range(3):
            click_step(page, STEP_TIMEOUT)
        picker = page.locator(".v-select").filter(has_text="Pick a robot")
        assert "robot 1" in picker.inner_text()
        before = _plots(page)
        picker.click()
        page.get_by_role("option", name="robot 5", exact=True).click()
        page.wait_for_function(
            "() => [...document.querySelectorAll('.v-select')]"
            ".some(e => e.innerText.includes('robot 5'))",
            timeout=STEP_TIMEOUT,
        )
        after = page.wait_for_function(
            "old => { const now = [...document.images].map(e => e.src);"
            " return now[0] !== old[0] && now.at(-1) !== old.at(-1) ? now : false; }",
            arg=before,
            timeout=STEP_TIMEOUT,
        ).json_value()
        # the plane (its ring) and the trait chart (the last figure) redraw
        assert after[0] != before[0] and after[-1] != before[-1]


def test_each_browser_tab_gets_its_own_model(browser, tmp_path):
    """Stepping in one tab leaves another tab's model where it was."""
    port = free_port()
    with serve(abm_viz("zero-sum", port), port, tmp_path / "server.log") as url:
        first, second = browser.new_page(), browser.new_page()
        try:
            for page in (first, second):
                page.goto(url)
                wait_for_counter(page, RENDER_TIMEOUT)
            click_step(first, STEP_TIMEOUT)
            second.reload()
            wait_for_counter(second, RENDER_TIMEOUT)
            assert counter(first) > 0
            assert counter(second) == 0
        finally:
            first.close()
            second.close()


def test_tracking_plays_30_seconds_without_an_error(browser, tmp_path):
    """Play for 30 s (Reset and Play again when a mission ends), picking robots meanwhile:
    the page never turns into a traceback (the trait chart's history read used to meet the
    collector mid-step: "all arrays must be same length")."""
    import time

    with opened_page(browser, "tracking", tmp_path, "played.png") as (page, problems):
        picker = page.locator(".v-select").filter(has_text="Pick a robot")
        play(page)
        start, picks, stepped = time.monotonic(), 0, 0
        while time.monotonic() - start < 30:
            page.wait_for_timeout(2_000)
            body = page.inner_text("body")
            assert "Traceback" not in body and "Error" not in body, body[-2000:]
            stepped = max(stepped, counter(page))  # before a Reset sets it back to 0
            if page.locator(".abm-finished").count():  # mission over: fly again
                page.get_by_role("button", name="Reset").click()
                page.get_by_text(re.compile(r"^Step: 0$")).wait_for(timeout=STEP_TIMEOUT)
                play(page)
            elif picks < 4:  # a pick reads the robot's history while Play steps
                picker.click()
                page.get_by_role("option", name=f"robot {2 + 3 * picks}", exact=True).click()
                picks += 1
        assert max(stepped, counter(page)) > 0 and picks >= 1
        if page.get_by_role("button", name="❚❚").count():
            pause(page)
    assert not problems, f"console errors, failed or outside requests: {problems}"
