"""The report's batches of runs (Report.map) and the reproduce driver's shared pool."""

from __future__ import annotations

import json
import os

import pytest
from sweep_models import toy_metrics

import abm.report as report_module
from abm.report import Report, run_reproduce
from abm.sweep import reuse_pool


def test_map_gives_the_serial_results_in_order_on_worker_processes(tmp_path, monkeypatch):
    monkeypatch.setattr(report_module, "SERIAL_BELOW", 0.0)  # any batch goes to the pool
    seeds = [5, 1, 4, 2, 3, 9, 0]
    serial = Report(tmp_path / "s", progress=False).map(toy_metrics, seeds, desc="toy")
    with reuse_pool():
        pooled = Report(tmp_path / "p", progress=False, engine="processes").map(
            toy_metrics, seeds, desc="toy"
        )
    assert [r["seed"] for r in pooled] == seeds
    # the first two run here (they time the batch), the rest in workers
    # (the pid itself, not an environment variable: a forkserver started by an earlier
    # test keeps the environment of its start)
    here = os.getpid()
    assert [r["pid"] != here for r in pooled] == [False, False] + [True] * 5
    assert all(r["pid"] == here for r in serial)
    strip = [{k: v for k, v in r.items() if k != "pid"} for r in serial]
    assert [{k: v for k, v in r.items() if k != "pid"} for r in pooled] == strip


def test_map_keeps_a_batch_that_costs_less_than_the_pool_in_this_process(tmp_path, monkeypatch):
    report = Report(tmp_path, progress=False, engine="processes")
    results = report.map(toy_metrics, range(6), desc="toy")  # ~1 ms runs: far below 0.5 s
    assert [r["seed"] for r in results] == list(range(6))
    assert all(r["pid"] == os.getpid() for r in results)


def test_report_engine_is_validated(tmp_path):
    with pytest.raises(ValueError, match="engine"):
        Report(tmp_path, engine="dask")


def test_reproduce_on_processes_writes_the_serial_section_and_its_time(tmp_path):
    """One section (foraging, quick) under run_reproduce's shared pool, against serial."""
    path = run_reproduce(tmp_path / "pool", quick=True, only=["foraging"], progress=False)
    serial = run_reproduce(
        tmp_path / "serial", quick=True, only=["foraging"], progress=False, engine="serial"
    )
    text, ref = path.read_text(), serial.read_text()
    assert "Sections took" in text and "50-foraging" in text

    def body(t: str) -> str:
        return "\n".join(x for x in t.splitlines() if not x.startswith(("Generated", "Sections")))

    assert body(text) == body(ref)


def test_sections_and_their_parts_run_on_workers_and_join_in_report_order(tmp_path, monkeypatch):
    import report_sections as rs

    sections = [("10-whole", rs.whole), ("20-parts", rs.in_parts)]
    monkeypatch.setattr(report_module, "reproduce_sections", lambda only: sections)
    # longest first: part a (5 s), the whole section (2 s), part b (1 s), part c (0.5 s)
    assert [(i, j) for _, i, j, _ in report_module._tasks(sections, True)] == [
        (1, 1), (0, 0), (1, 0), (1, 2),
    ]  # fmt: skip
    forked = report_module._fork_safe()  # no thread left by an earlier test: workers fork
    pooled = run_reproduce(tmp_path / "p", quick=True, progress=False).read_text()
    serial = run_reproduce(tmp_path / "s", quick=True, progress=False, engine="serial")
    pids = {p.name: int(p.read_text()) for p in (tmp_path / "p").glob("pid-*")}
    assert set(pids) == {"pid-whole", "pid-a", "pid-b", "pid-c"}
    assert os.getpid() not in pids.values()  # every task in a worker process

    def body(t: str) -> str:
        return "\n".join(x for x in t.splitlines() if not x.startswith(("Generated", "Sections")))

    assert body(pooled) == body(serial.read_text())
    assert pooled.count("## In parts") == 1  # the parts under one title, in their order
    assert pooled.index("part b") < pooled.index("part a") < pooled.index("part c")
    assert "**3 of 4 checks reproduced**" in pooled
    timings = json.loads((tmp_path / "p" / "timings.json").read_text())
    assert list(timings["sections"]) == ["10-whole", "20-parts"]
    assert set(timings["cpu"]) == {"10-whole", "20-parts"}
    # each worker's share of the sections' CPU, busiest first, adds up to the sections'
    workers = timings["workers"]
    assert 1 <= len(workers) <= 2 and workers == sorted(workers, reverse=True)
    assert sum(workers) == pytest.approx(sum(timings["cpu"].values()))
    # a section's preload modules are imported once, here, before the workers fork; when a
    # thread left by an earlier test keeps the report from forking, in the worker that runs it
    imported_in = int((tmp_path / "p" / "shared-imported-in").read_text())
    if forked:
        assert imported_in == os.getpid()
    else:
        assert imported_in == pids["pid-whole"]
