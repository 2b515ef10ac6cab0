"""A module a test report section shares through ``preload``: it records where it was
imported (tests/abm/test_report.py)."""

import os

IMPORTED_IN = os.getpid()
