"""What importing costs: the report's worker processes import every section's module but
never plot, so matplotlib (and scipy.stats, scipy.optimize) wait for the first figure or
test that needs them (benchmarks/bench_memory.py measures the megabytes)."""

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


def test_a_report_worker_imports_no_plotting_nor_statistics():
    warm_up = (
        "from abm.report import _warm_up, reproduce_sections\n"
        "_warm_up([name for name, _ in reproduce_sections()])"
    )
    assert loaded_after(warm_up) == "[]"  # every scenario and abm's modules among them


def test_the_first_figure_imports_matplotlib_and_the_first_solve_scipy_optimize():
    first = PROBE.format(statement="from abm.report import subplots; subplots()")
    then = "from abm.games import solve_zero_sum; solve_zero_sum([[1, -1], [-1, 1]])"
    assert loaded_after(first + then).splitlines() == [
        "['matplotlib']",
        "['matplotlib', 'scipy.optimize']",
    ]
