"""Test-wide settings.

Property tests run without Hypothesis's per-example deadline (a loaded 2-core CI machine
makes timings meaningless; speed lives in benchmarks/) and derandomised, so a CI run is
reproducible: the same examples every time.
"""

from hypothesis import settings

settings.register_profile("project", deadline=None, derandomize=True, print_blob=True)
settings.load_profile("project")
