"""What the report's "no searched reading is consistent with Tables 7 and 6 together" could
have missed (issue 30): the report's own search procedure run against papers that some
reading of the tracking space did make.

Each replicate plants a truth, a reading of the whole space other than the preset (drawn as
``abm check --study search`` draws one: :func:`abm.studies.check.search.plant_truth`),
makes a synthetic paper from it on fresh seeds exactly as the explorer's check does (the
paper's 10 missions per condition, Table 7's sd its own runs', Table 6's noise the
reading's own: :func:`abm.studies.check.explore.synthetic_targets`), then runs
:func:`analysis.search_report.search_and_confirm` against it: the report's budgeted
searches and their confirmation on fresh seeds, on the same settings. The replicate's row
says whether the confirmation called some reading consistent with each table and with both
together (the report's verdicts), how many distinct readings the searches tried, and
whether they tried the truth's own. The detection rate over replicates, with its
Clopper-Pearson interval, is how often the procedure would have found a reading had one of
the space made the paper: "none found" is evidence against "some reading makes the paper"
only as far as that rate is high.

    PYTHONPATH=. .venv/bin/python -m analysis.search_power [--truths 30] [--workers 2]

writes ``analysis/checks/search_power.csv`` (one row per replicate, resumable: rows kept
under ``--work`` are reused) and prints the rates; the report's search section quotes them
when the file's settings are the report's (:func:`analysis.search_report.power_quote`).
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import json
import shutil
from dataclasses import replace
from pathlib import Path
from typing import Any

import pandas as pd

from analysis import search_report as sr
from analysis.search_report import POWER_ARTIFACT as ARTIFACT
from analysis.search_report import POWER_VERDICTS as VERDICTS
from analysis.search_report import power_quote
from analysis.search_report import power_rates as rates
from analysis.search_report import power_settings as settings

#: root seed of the replicates (fresh: the report's own runs use 50_000 and 65_000)
SEED = 31
#: the checked-in artifact's truths (the default reproduces it)
TRUTHS = 30
__all__ = ["ARTIFACT", "SEED", "TRUTHS", "VERDICTS", "power_quote", "rates", "replicate", "run",
           "settings"]  # fmt: skip


def replicate(b: int, quick: bool, work: Path) -> dict[str, Any]:
    """Replicate ``b``: its planted truth, paper, search and confirmation (module docstring)."""
    from abm.explore import CONSISTENT, load_spec
    from abm.studies.check.common import _int_seed, replicate_seed
    from abm.studies.check.explore import ExploreCheck, synthetic_targets
    from abm.studies.check.search import SearchCheck, plant_truth
    from abm.studies.search_repeats import distinct_readings

    spec = load_spec(sr.SCENARIO, quick=quick)
    truth_ss, paper_ss, search_ss, confirm_ss = replicate_seed(SEED, b).spawn(4)
    truth, _ = plant_truth(SearchCheck(sr.SCENARIO, quick=quick), spec, [], truth_ss)
    one = replace(spec, subset=(truth,), keep=None)
    targets, _ = synthetic_targets(one, 0, paper_ss, ExploreCheck(sr.SCENARIO, quick=quick))
    folder = work / f"replicate-{b}"
    shutil.rmtree(folder, ignore_errors=True)
    try:
        res, candidates, conf = sr.search_and_confirm(
            spec, folder, _int_seed(search_ss), _int_seed(confirm_ss), quick, "serial", targets
        )
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    key = sorted((c, str(v)) for c, v in truth.items())
    tried = set().union(*(distinct_readings(r) for r in res.searches))
    cols = list(spec.choices)
    t = conf.table
    ranked = [sr._slug(x) for x in conf.spec.combined or conf.tables]
    row: dict[str, Any] = {
        "replicate": b,
        "settings": settings(quick),
        "truth": ";".join(f"{c}={v}" for c, v in key),
        "tried": len(tried),
        "truth_tried": tuple(str(truth[c]) for c in cols) in tried,
        "confirmed": len(candidates),
        "truth_confirmed": any(
            sorted((c, str(v)) for c, v in r.items()) == key for r in candidates
        ),
    }
    for s in VERDICTS[:-1]:
        row[f"found_{s}"] = bool((t[f"verdict_{s}"] == CONSISTENT).any())
    together = (t[[f"verdict_{s}" for s in ranked]] == CONSISTENT).all(axis=1)
    row["found_combined"] = bool(together.any())
    row["best_p_combined"] = float(t.p.iloc[0])
    return row


def run(truths: int, quick: bool, work: Path, workers: int | None) -> pd.DataFrame:
    """Every replicate's row (those stored under ``work`` reused), in replicate order."""
    work.mkdir(parents=True, exist_ok=True)
    rows: dict[int, dict[str, Any]] = {}
    for b in range(truths):
        f = work / f"row-{b}.json"
        if f.exists():
            stored = json.loads(f.read_text())
            if stored.get("settings") == settings(quick):
                rows[b] = stored
    todo = [b for b in range(truths) if b not in rows]
    with cf.ProcessPoolExecutor(workers) as pool:
        futures = {pool.submit(replicate, b, quick, work): b for b in todo}
        for fut in cf.as_completed(futures):
            b = futures[fut]
            rows[b] = fut.result()
            (work / f"row-{b}.json").write_text(json.dumps(rows[b]))
            print(f"replicate {b}: {_line(rows[b])}", flush=True)
    return pd.DataFrame([rows[b] for b in range(truths)])


def _line(row: dict[str, Any]) -> str:
    found = ", ".join(s for s in VERDICTS if row[f"found_{s}"]) or "nothing"
    return f"{row['tried']} readings tried, truth tried {row['truth_tried']}; found {found}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--truths", type=int, default=TRUTHS)
    ap.add_argument("--quick", action="store_true", help="the quick report's settings")
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--work", type=Path, default=Path("results/search-power"))
    ap.add_argument("--out", type=Path, default=ARTIFACT)
    args = ap.parse_args()
    df = run(args.truths, args.quick, args.work, args.workers)
    old = pd.read_csv(args.out) if args.out.exists() else pd.DataFrame()
    if len(old):
        old = old[old.settings != settings(args.quick)]
    pd.concat([old, df], ignore_index=True).to_csv(args.out, index=False)
    pd.set_option("display.width", 200)
    print(rates(df).round(3).to_string(index=False))
    print(power_quote(args.quick, args.out))


if __name__ == "__main__":
    main()
