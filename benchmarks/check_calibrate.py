"""Is ``abm calibrate`` calibrated? Two tables for the room (or another scenario):

1. the truth's own distance under the paper's noise model at ``--missions`` 1, 2, 3, 10:
   medians and quartiles of chi2 / dof over ``--truths`` truths drawn from the priors, beside
   the nominal quartiles of chi2_dof / dof, and the median of the stochastic route's
   log-density (relative to the kernel's maximum) beside its nominal -median(chi2_dof) / 2;
2. the 90 % interval's coverage across ``--coverage-truths`` truths drawn from the priors, each
   calibrated as a user would (stochastic route, small population), with a Clopper-Pearson
   interval (``scipy.stats.binomtest(k, n).proportion_ci(method="exact")``).

    .venv/bin/python benchmarks/check_calibrate.py [--scenario leaving-room]
        [--param eta=0.001:0.1] [--truths 20] [--coverage-truths 20] [--population 20]
        [--generations 3] [--calib-missions 1] [--target-runs 20] [--pilot 20]
"""

from __future__ import annotations

import argparse
import tempfile
import time

import numpy as np
import pandas as pd
from scipy.stats import binomtest

from abm.calibrate import make_priors, reading_space, run_calibrate, synthetic_targets
from abm.calibrate_noise import truth_scores, truth_table
from abm.explore import load_spec
from abm.scenarios import resolve_model


def coverage(args: argparse.Namespace) -> pd.DataFrame:
    """One row per truth: its values, each parameter's 90 % interval and whether it holds it."""
    spec = load_spec(args.scenario)
    priors = make_priors(resolve_model(spec.scenario), args.param, args.log)
    reading = reading_space(spec, priors)[0]
    rng = np.random.default_rng(np.random.SeedSequence(args.seed, spawn_key=(2,)))
    rows = []
    for i in range(args.coverage_truths):
        values = [p.value(rng.uniform(*p.bounds)) for p in priors]
        targets = synthetic_targets(spec, reading, priors, values, args.target_runs,
                                    args.seed + 1000 + i)  # fmt: skip
        with tempfile.TemporaryDirectory() as out:
            res = run_calibrate(
                args.scenario, out, args.param, log=args.log, targets=targets,
                population=args.population, generations=args.generations,
                missions=args.calib_missions, seed=args.seed + i, engine="serial",
                progress=False, predictive_draws=10, figures=False, pilot=args.pilot,
            )  # fmt: skip
        row = {"truth": i, "settled": res.settled}
        for p, v in zip(priors, values, strict=True):
            lo, hi = res.interval(p.name)
            row.update({p.name: v, f"{p.name}_q05": lo, f"{p.name}_q95": hi,
                        f"{p.name}_covered": lo <= v <= hi})  # fmt: skip
        rows.append(row)
        print(f"  truth {i}: {row}", flush=True)
    return pd.DataFrame(rows)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="leaving-room")
    ap.add_argument("--param", action="append", default=None)
    ap.add_argument("--log", action="append", default=[])
    ap.add_argument("--missions", type=int, nargs="+", default=[1, 2, 3, 10])
    ap.add_argument("--truths", type=int, default=20)
    ap.add_argument("--coverage-truths", type=int, default=20)
    ap.add_argument("--population", type=int, default=20)
    ap.add_argument("--generations", type=int, default=3)
    ap.add_argument("--calib-missions", type=int, default=1)
    ap.add_argument("--target-runs", type=int, default=20)
    ap.add_argument("--pilot", type=int, default=20)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    args.param = args.param or ["eta=0.001:0.1"]
    start = time.perf_counter()
    scores = truth_scores(args.scenario, args.param, args.missions, args.truths, log=args.log,
                          target_runs=args.target_runs, pilot=args.pilot,
                          seed=args.seed)  # fmt: skip
    print(f"the truth's own distance ({args.scenario}, {args.truths} truths from the priors "
          f"{args.param}, targets from {args.target_runs} runs, pilot {args.pilot}):")  # fmt: skip
    print(truth_table(scores).to_string(index=False, float_format=lambda x: f"{x:.3g}"))
    if args.coverage_truths:
        cov = coverage(args)
        print(f"90 % interval coverage over {len(cov)} truths (population {args.population}, "
              f"{args.generations} generations, {args.calib_missions} mission(s)):")  # fmt: skip
        for name in [p.split("=")[0] for p in args.param]:
            k, n = int(cov[f"{name}_covered"].sum()), len(cov)
            ci = binomtest(k, n).proportion_ci(method="exact")
            print(f"  {name}: {k} of {n} = {k / n:.2f}, 95 % Clopper-Pearson "
                  f"[{ci.low:.2f}, {ci.high:.2f}] (nominal 0.90)")  # fmt: skip
        print(f"  settled: {int(cov.settled.sum())} of {len(cov)}")
    print(f"({time.perf_counter() - start:.0f} s)")


if __name__ == "__main__":
    main()
