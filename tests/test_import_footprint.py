"""What importing costs: the framework, every scenario and the study modules never plot nor
test, so matplotlib (and scipy.stats, scipy.optimize) wait for the first figure or test
that needs them (benchmarks/bench_memory.py measures the megabytes). The report loads its
sections and the modules they share (abm.report.PRELOAD) once before it forks its workers,
which share those pages."""

import subprocess
import sys

PROBE = """
import sys
{statement}
print(sorted(m for m in ("matplotlib", "scipy.stats", "scipy.optimize") if m in sys.modules))
"""


def loaded_after(statement: str) -> str:
    code = PROBE.format(statement=statement)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return out.stdout.strip()


def test_the_framework_and_scenarios_import_no_plotting_nor_statistics():
    modules = (
        "abm", "abm.sweep", "abm.explore", "abm.sensitivity", "abm.collect", "abm.report",
        "models.zero_sum", "models.leaving_room", "models.tracking", "models.foraging",
    )  # fmt: skip
    assert loaded_after("\n".join(f"import {m}" for m in modules)) == "[]"


def test_the_first_figure_imports_matplotlib_and_the_first_solve_scipy_optimize():
    first = PROBE.format(statement="from abm.report import subplots; subplots()")
    then = "from abm.games import solve_zero_sum; solve_zero_sum([[1, -1], [-1, 1]])"
    assert loaded_after(first + then).splitlines() == [
        "['matplotlib']",
        "['matplotlib', 'scipy.optimize']",
    ]
