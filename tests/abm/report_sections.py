"""Two tiny report sections for tests/abm/test_report.py, importable by module path so
that the report's worker processes can load them: one whole, one in parts."""

from __future__ import annotations

import os

PARTS = {"b": (1.0, 1.0), "a": (5.0, 5.0), "c": (0.5, 0.5)}


def whole(report) -> None:
    sec = report.section("Whole")
    sec.text(f"one block ({'quick' if report.quick else 'full'})")
    sec.verdict("whole", "1", "1", True)
    (report.out_dir / "pid-whole").write_text(str(os.getpid()))
    import report_shared

    (report.out_dir / "shared-imported-in").write_text(str(report_shared.IMPORTED_IN))


def in_parts(report, part: str | None = None) -> None:
    sec = report.section("In parts")
    for key in PARTS if part is None else [part]:
        sec.text(f"part {key}")
        sec.verdict(f"part {key}", "x", "x", key != "c")
        (report.out_dir / f"pid-{key}").write_text(str(os.getpid()))


def _parts(quick: bool):
    return list(PARTS.items())


in_parts.parts = _parts
whole.cost = (2.0, 2.0)
whole.preload = lambda quick: ("report_shared",)
