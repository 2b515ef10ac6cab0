"""How often ``above_noise`` calls a factor that does nothing "above noise": the null factor's
calibration (``abm.sensitivity``), printed as a table.

For each method and size, ``--seeds`` analyses (root seeds 0, 1, ...) of a cheap model
(``tests/abm/sensitivity_models.py``: ``y = slope * effect + N(0, 1)``) with three factors
besides the null one: ``inert`` (taken and ignored), ``shift`` (one extra draw: only the
random stream moves) and ``effect`` (a real small effect, :data:`SLOPE` against unit noise).
Common seeds, 2 replications. Each row: how many analyses called ``inert`` and ``shift``
above noise (the false-positive rate) and ``effect`` above noise (the power), with
Clopper-Pearson 95 % intervals. ``--tracking N`` adds the headline row: the report's
tracking design (10 trajectories, 4 seeds per point, its factors) with ``ignored`` and
``shift`` added as factors, over N root seeds, counted per analysis and metric.

    PYTHONPATH=. .venv/bin/python benchmarks/check_sensitivity.py --seeds 40 --tracking 10

The size from which the upper bound of the shift's false-positive rate is at most 5 % is
``abm.sensitivity.CALIBRATED_SAMPLES``.

Measured 2026-12-23 (``--seeds 80``; tracking ``--tracking 10`` then ``--tracking 20
--tracking-first 10``, 30 analyses of up to 6 metrics each), "above noise" counts with
Clopper-Pearson 95 % intervals:

    method  samples  inert                   shift                   power (effect)
    morris   4       0/80 0.00 [0.00, 0.05]  2/80 0.03 [0.00, 0.09]  42/80 0.53 [0.41, 0.64]
    morris  10       0/80 0.00 [0.00, 0.05]  0/80 0.00 [0.00, 0.05]  61/80 0.76 [0.65, 0.85]
    morris  20       0/80 0.00 [0.00, 0.05]  0/80 0.00 [0.00, 0.05]  76/80 0.95 [0.88, 0.99]
    morris  40       0/80 0.00 [0.00, 0.05]  0/80 0.00 [0.00, 0.05]  80/80 1.00 [0.95, 1.00]
    sobol    8       0/80 0.00 [0.00, 0.05]  0/80 0.00 [0.00, 0.05]  17/80 0.21 [0.13, 0.32]
    sobol   16       0/80 0.00 [0.00, 0.05]  0/80 0.00 [0.00, 0.05]  11/80 0.14 [0.07, 0.23]
    sobol   32       0/80 0.00 [0.00, 0.05]  0/80 0.00 [0.00, 0.05]  41/80 0.51 [0.40, 0.63]
    sobol   64       0/80 0.00 [0.00, 0.05]  0/80 0.00 [0.00, 0.05]  78/80 0.97 [0.91, 1.00]
    tracking, the report's full design (Morris, 10 trajectories, 4 seeds per point), per
    analysis and metric: ignored 0/167 [0.00, 0.02], shift 1/167 [0.00, 0.03]

(0 of 80 has the upper bound 0.045: 80 analyses are the fewest that can show <= 5 %.)
Before the null factor had its own streams per Morris trajectory (its 4 grid levels were
4 streams shared by every trajectory) the shift was above noise in 15-20 % of the cheap
analyses at every size; with the old dummy (no streams at all) the issue counted 5-6 of 6.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
import warnings
from pathlib import Path

import pandas as pd
from scipy.stats import binomtest

sys.path.insert(0, str(Path(__file__).parents[1] / "tests" / "abm"))

from sensitivity_models import StreamModel, probe_of

from abm.sensitivity import NULL, Factor, SensitivityWarning, run_sensitivity

SIZES = {"morris": (4, 10, 20, 40), "sobol": (8, 16, 32, 64)}
FACTORS = [Factor("effect", 0, 1), Factor("inert", 0, 1), Factor("shift", 0, 1)]
#: The effect's slope against unit noise, per method: Morris compares mean absolute
#: elementary effects (slope 2: about 1.7 times the null's mu* at 2 seeds per point), Sobol
#: shares of variance (slope 4: the effect's variance 4/3 against the noise's 1/2; at slope
#: 2 the noise explains more than the effect and ST cannot put it above the null's)
SLOPE = {"morris": 2.0, "sobol": 4.0}


def rate(k: int, n: int) -> str:
    ci = binomtest(k, n).proportion_ci(method="exact")
    return f"{k}/{n} = {k / n:.2f} [{ci.low:.2f}, {ci.high:.2f}]"


def upper(k: int, n: int) -> float:
    return float(binomtest(k, n).proportion_ci(method="exact").high)


def cheap(method: str, samples: int, seeds: int, folder: Path, slope: float) -> dict[str, int]:
    hits = {"inert": 0, "shift": 0, "effect": 0, "n": 0}
    for seed in range(seeds):
        res = run_sensitivity(
            StreamModel, method, FACTORS, folder / f"{method}-{samples}-{seed}",
            samples=samples, replications=2, seed=seed, fixed={"slope": slope},
            engine="serial", progress=False, figure=False,
        )  # fmt: skip
        above = res.indices.set_index("parameter").above_noise
        for name in ("inert", "shift", "effect"):
            hits[name] += bool(above[name])
        hits["n"] += 1
    return hits


def tracking(seeds: int, folder: Path, first: int = 0) -> dict[str, int]:
    sys.path.insert(0, str(Path(__file__).parents[1]))
    from analysis.explore_report import (
        FACTORS as TRACKING_FACTORS,
    )
    from analysis.explore_report import (
        ROOT_SEED,
        SENSITIVITY_METRICS,
        cohesion_at_step,
    )
    from models.tracking import TargetTrackingModel

    probe = probe_of(TargetTrackingModel)
    factors = [*TRACKING_FACTORS, Factor("ignored", 0, 1), Factor("shift", 0, 1)]
    hits = {"inert": 0, "shift": 0, "n": 0}
    for seed in range(first, first + seeds):
        res = run_sensitivity(
            probe, "morris", factors, folder / f"tracking-{seed}", samples=10, replications=4,
            seed=ROOT_SEED + seed, fixed={"n_robots": 20, "shot_model": "eq47",
                                          "collect_every": 10},
            metrics=SENSITIVITY_METRICS, collect_steps=True, derive=cohesion_at_step,
            engine="serial", progress=False, figure=False,
        )  # fmt: skip
        idx = res.indices
        for _, d in idx.groupby("metric"):
            above = d.set_index("parameter").above_noise
            hits["inert"] += bool(above["ignored"])
            hits["shift"] += bool(above["shift"])
            hits["n"] += 1
        print(f"  tracking seed {ROOT_SEED + seed}: {len(idx.metric.unique())} metrics", flush=True)
    return hits


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=40, help="analyses per method and size")
    ap.add_argument("--tracking", type=int, default=0, help="tracking analyses (0: none)")
    ap.add_argument(
        "--tracking-first", type=int, default=0, help="the first tracking root seed's offset"
    )
    ap.add_argument("--methods", default="morris,sobol", help="comma-separated; '' for none")
    ap.add_argument("--slope", type=float, default=None, help="the effect's slope (default: SLOPE)")
    args = ap.parse_args()
    warnings.simplefilter("ignore", SensitivityWarning)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for method in filter(None, args.methods.split(",")):
            for samples in SIZES[method]:
                t = time.perf_counter()
                slope = SLOPE[method] if args.slope is None else args.slope
                h = cheap(method, samples, args.seeds, Path(tmp), slope)
                rows.append({
                    "model": "StreamModel", "method": method, "samples": samples, "slope": slope,
                    "inert above noise": rate(h["inert"], h["n"]),
                    "shift above noise": rate(h["shift"], h["n"]),
                    "shift FPR upper": round(upper(h["shift"], h["n"]), 3),
                    "power (effect)": rate(h["effect"], h["n"]),
                    "seconds": round(time.perf_counter() - t, 1),
                })  # fmt: skip
                print(rows[-1], flush=True)
        if args.tracking:
            t = time.perf_counter()
            h = tracking(args.tracking, Path(tmp), args.tracking_first)
            rows.append({
                "model": "tracking (report)", "method": "morris", "samples": 10,
                "inert above noise": rate(h["inert"], h["n"]),
                "shift above noise": rate(h["shift"], h["n"]),
                "shift FPR upper": round(upper(h["shift"], h["n"]), 3),
                "power (effect)": "-", "seconds": round(time.perf_counter() - t, 1),
            })  # fmt: skip
    table = pd.DataFrame(rows)
    print(f"\nabove_noise against the null factor {NULL} (common seeds; counts, CP 95 %):")
    print(table.to_string(index=False))
    for method in filter(None, args.methods.split(",")):
        ok = table[(table.method == method) & (table.model == "StreamModel")]
        ok = ok[ok["shift FPR upper"] <= 0.05]
        print(
            f"{method}: FPR upper bound <= 5 % from samples = "
            f"{int(ok.samples.min()) if len(ok) else 'none measured'}"
        )


if __name__ == "__main__":
    main()
