"""``abm search``'s costs on this machine: trials per second on each engine, the per-trial
overhead of Optuna's storage (journal file vs SQLite), and an estimate for 64 workers
sharing one PostgreSQL study.

    .venv/bin/python benchmarks/bench_search.py [--scenario tracking] [--quick]
        [--budget 8] [--max-missions 2] [--engines serial,processes,dask] [--objectives tables]
        [--storage-trials 200]

Each engine's search is timed after a 2-trial warm-up search (the kernels loaded).

Storage overhead: ``--storage-trials`` ask / set_user_attr / tell cycles on an empty
objective, timed on ``JournalStorage(JournalFileBackend)`` and ``RDBStorage("sqlite:///")``
in a temporary folder (what a trial costs the study, its missions left out; abm search
writes one user attribute per rung). 64-worker estimate: each worker spends
``t_trial`` (measured here, per trial, one worker) on missions and ``t_store`` on the
study; a shared RDB serialises the writes, so 64 workers run at most
``min(64 / t_trial, 1 / t_store_write)`` trials per second, ``t_store_write`` taken as
this machine's SQLite time per trial (a PostgreSQL server on a LAN adds a round trip of
about 0.5 ms per call, and TPE's ask reads every finished trial: its cost grows with the
study; both are stated, not measured).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

WORKERS = 64


def storage_seconds(storage: object, trials: int) -> float:
    """Seconds per ask / set_user_attr / tell cycle on ``storage``."""
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(
        storage=storage, study_name="bench", sampler=optuna.samplers.RandomSampler(seed=0)
    )  # random sampling: the storage's cost alone, not TPE's
    t0 = time.perf_counter()
    for _ in range(trials):
        trial = study.ask()
        x = trial.suggest_float("x", 0, 1)
        trial.set_user_attr("stats", {"score": x, "missions": 2})
        study.tell(trial, x)
    return (time.perf_counter() - t0) / trials


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="tracking")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--budget", type=int, default=8)
    ap.add_argument("--max-missions", type=int, default=2)
    ap.add_argument("--engines", default="serial,processes")
    ap.add_argument("--objectives", default="combined")
    ap.add_argument("--storage-trials", type=int, default=200)
    args = ap.parse_args()
    from optuna.storages import JournalStorage, RDBStorage
    from optuna.storages.journal import JournalFileBackend

    from abm.search import run_search

    with tempfile.TemporaryDirectory() as tmp:
        journal = storage_seconds(
            JournalStorage(JournalFileBackend(str(Path(tmp) / "j.journal"))), args.storage_trials
        )
        sqlite = storage_seconds(RDBStorage(f"sqlite:///{tmp}/s.db"), args.storage_trials)
    print(f"storage per trial: journal file {journal * 1e3:.1f} ms, sqlite {sqlite * 1e3:.1f} ms")
    with tempfile.TemporaryDirectory() as tmp:  # warm: the kernels loaded, compiled if new
        run_search(
            args.scenario, Path(tmp) / "w", budget=2, quick=args.quick, engine="serial",
            objectives=args.objectives, min_missions=1, max_missions=args.max_missions,
            figures=False, patience=10**6, seed=1,
        )  # fmt: skip
    per_trial = {}
    for engine in args.engines.split(","):
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            res = run_search(
                args.scenario, Path(tmp) / "s", budget=args.budget, quick=args.quick,
                objectives=args.objectives, engine=engine, min_missions=1,
                max_missions=args.max_missions, figures=False, patience=10**6, seed=0,
            )  # fmt: skip
            dt = time.perf_counter() - t0
        n = len(res.table)
        per_trial[engine] = dt / n
        print(
            f"{engine}: {n} trials, {res.summary.ran} missions in {dt:.1f} s: "
            f"{n / dt:.3f} trials/s ({dt / n:.2f} s per trial, the engine's start-up and the "
            "final importances included; kernels warm)"
        )
    t_trial = min(per_trial.values())
    rate = min(WORKERS / t_trial, 1 / sqlite)
    print(
        f"{WORKERS} workers on one PostgreSQL study (estimate): at most {rate:.1f} trials/s "
        f"({WORKERS} / {t_trial:.2f} s per trial, capped by the store's {1 / sqlite:.0f} "
        "trials/s measured on SQLite here; a LAN round trip of ~0.5 ms per call and TPE's "
        "ask over a growing study not measured)"
    )
    sys.stdout.flush()


if __name__ == "__main__":
    main()
