"""The notebooks run top to bottom under a real Jupyter kernel, in their quick size.

They are committed without outputs (outputs go stale); a notebook with outputs fails here.
The sentences a notebook writes from its numbers are checked against those numbers (a cell
appended to the run), and nothing the notebook shows may load from outside the machine.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import nbclient
import nbformat
import pytest

NOTEBOOKS = sorted((Path(__file__).resolve().parents[1] / "notebooks").glob("*.ipynb"))

#: Run after a notebook, in its kernel: the findings it displayed (``findings``, a list of
#: sentences) say what its numbers say.
CHECKS = {
    "01_zero_sum": """
text = " ".join(findings)
assert f"{N_ITERATIONS} iterations, {len(SEEDS)} seeds" in text, text
for row in (literal, classic):
    assert f"{row.mean_payoff_b:.4f}" in text and f"{row.freq_B4:.0%}" in text, text
assert f"{literal.exploitability:.2f}" in text and f"{classic.exploitability:.3f}" in text
gaps = [abs(row.mean_payoff_b - solution.col_value) for row in (classic, literal)]
assert ("as classic fictitious play it is the closer" in text) == (gaps[0] < gaps[1]), text
assert ("read literally it is the closer" in text) == (gaps[0] >= gaps[1]), text
closer = classic.freq_error_B < literal.freq_error_B
assert ("frequencies are closer to the optimum" in text) == closer, text
lower = classic.exploitability < literal.exploitability
assert (", lower than read literally" in text) == lower, text
""",
    "03_target_tracking": """
text = " ".join(findings)
best = table7.best_location_error
for value in [*best, *table7.mean_location_error.agg(["min", "max"])]:
    assert f"{value:.1f}" in text, (value, text)
for value in table6.cooperation_mean:
    assert f"{value:.2f}" in text, (value, text)
for value in table7.total_time:
    assert f"{value:.0f}" in text, (value, text)
between = min(best[10], best[50]) <= best[20] <= max(best[10], best[50])
assert ("20 robots fall in between" in text) == between, text
assert ("do not fall in between" in text) == (not between), text
closer = best[50] < best[10]
assert ("50 robots come closer" in text) == closer, text
# a range whose two ends print alike reads as one value ("100% to 100%" was printed)
assert not re.search(r"(?<![\\d.])(\\d+(?:\\.\\d+)?%?) to \\1(?![\\d.%])", text), text
""",
    "04_resilience_sweep": """
text = " ".join(findings)
lcf = mean[f"largest_cluster_fraction@{SNAPSHOT}"]
first, last, inner = lcf.iloc[0], lcf.iloc[-1], lcf.iloc[1:-1]
if "forms a U" in text:  # an inner point below both ends
    assert inner.min() < min(first, last), lcf
if "inverted U" in text:  # an inner point above both ends
    assert inner.max() > max(first, last), lcf
assert ("forms a U" in text) != ("inverted U" in text) or "within its 95 % bands" in text or (
    "falls" in text
), text
if "forms a U" in text:
    assert f"lowest, {lcf.min():.2f}, at {int(lcf.idxmin())} of 20" in text, text
assert f"{first:.2f} with no courageous robot" in text or f"{first:.2f} with none" in text
best = mean["best_location_error"]
assert f"{best.iloc[0]:.2f} units with none" in text, text
assert f"from {REPLICATIONS} replications" in text, text
""",
}
#: Words the findings used to carry whatever the numbers said.
STALE = [
    "(11.5, 13.6, 8.4)",
    "inverted U. A few courageous",
    "about 0.23 units with none",
    "B's mean payoff is close to the game value",
]
#: Addresses a page may load from: the machine itself (and inline data).
LOCAL = re.compile(r"^(https?|wss?)://(127\.0\.0\.1|localhost|\[::1\])[:/]")


def test_the_notebooks_are_there():
    names = [nb.name for nb in NOTEBOOKS]
    assert names == [
        "01_zero_sum.ipynb",
        "02_leaving_room.ipynb",
        "03_target_tracking.ipynb",
        "04_resilience_sweep.ipynb",
    ], names


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_notebook_has_no_committed_outputs(path):
    nb = nbformat.read(path, as_version=4)
    stale = [i for i, c in enumerate(nb.cells) if c.cell_type == "code" and c.outputs]
    assert not stale, f"{path.name}: cells {stale} have outputs; clear them before committing"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_notebook_prose_carries_no_fixed_numbers(path):
    markdown = " ".join(c.source for c in nbformat.read(path, as_version=4).cells)
    assert not [s for s in STALE if s in markdown], path.name


def _outside_addresses(nb) -> list[str]:
    """Every http(s)/ws address in the outputs and the widgets' state that is not local."""
    shown = json.dumps([c.get("outputs", []) for c in nb.cells]) + json.dumps(nb.metadata)
    found = re.findall(r"(?:https?|wss?)://[^\s\"'\\<>)]+", shown)
    return sorted({url for url in found if not LOCAL.match(url)})


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_notebook_runs_and_says_what_its_numbers_say(path, tmp_path, monkeypatch):
    monkeypatch.setenv("ABM_NOTEBOOK_QUICK", "1")
    monkeypatch.setenv("MPLBACKEND", "module://matplotlib_inline.backend_inline")
    # as a user's kernel: Solara skips its calls home under pytest and once ~/.solara says
    # it checked, so neither may hide them here
    monkeypatch.delenv("PYTEST_CURRENT_TEST", raising=False)
    monkeypatch.setenv("SOLARA_HOME", str(tmp_path / "solara-home"))
    nb = nbformat.read(path, as_version=4)
    check = CHECKS.get(path.stem)
    if check:
        code = "import json, re\n" + check + "print(json.dumps(findings))"
        nb.cells.append(nbformat.v4.new_code_cell(code))
    client = nbclient.NotebookClient(
        nb,
        timeout=300,
        kernel_name="python3",
        resources={"metadata": {"path": str(tmp_path)}},
        store_widget_state=True,
    )
    client.execute()  # raises CellExecutionError, naming the cell, on any error
    if check:  # the findings checked are the ones displayed
        findings = json.loads(nb.cells[-1].outputs[-1]["text"].strip().splitlines()[-1])
        shown = [
            o["data"]["text/markdown"]
            for c in nb.cells[:-1]
            for o in c.get("outputs", [])
            if "text/markdown" in o.get("data", {})
        ]
        assert "\n".join(f"- {line}" for line in findings) in shown
    outside = _outside_addresses(nb)
    assert not outside, f"{path.name} shows content loaded from outside: {outside}"
