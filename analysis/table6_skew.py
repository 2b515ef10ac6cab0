"""Why the explorer's Table 6 test rejects its truth more than 5 % of the time (issue 28):
a bank of missions of every reading of the quick tracking space at Table 6's conditions
(eq. 46, N = 10, 20, 30), resampled as the check makes a paper and our runs.

For each reading (the truth), condition and trait (courage, fear: the two numbers the test
keeps), the paper's number is the mean of 10 missions and ours the mean of ``r`` other
missions of the same reading, disjoint, drawn from the bank; the paper's side carries the
reading's own noise, as ``Target.paper_runs`` declares. Two tests of each number:

- **estimated**: ``d / (s sqrt(1/r + 1/10))`` against Student's t on ``r - 1`` degrees of
  freedom, ``s`` the sd of our ``r`` missions: the explorer's per-number test without the
  variance prior (exact for normal missions);
- **known**: the same ``d`` over the bank's sd, against the normal.

Printed per cell: the trait means' skewness over the bank and the two rejection rates at
each ``r``; with ``--bootstrap``, for the cells with ``|skew| >= 1``, a bootstrap-t of our
own missions too (:func:`bootstrap_rates`); with ``--independent``, the estimated test with
its variance taken from ``v`` other missions, disjoint from our ``r`` and the paper's 10
(:func:`independent_rates`: is it the variance's dependence on our mean, or its noise?);
with ``--kurtosis``, the t reference on degrees of freedom corrected for the missions'
kurtosis (:func:`kurtosis_rates`).
Run: ``.venv/bin/python -m analysis.table6_skew [--missions 200] [--resamples 3000]
[--bootstrap] [--independent] [--kurtosis]`` (about 35 s on 2 cores, 10 s more with ``--bootstrap``;
docs/explore-test.md, "What Table 6's shortfall is").
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import os

import numpy as np
import pandas as pd

#: the sizes of our side tried (the report's 2-10, and what would carry Table 6)
SIZES = (5, 10, 20, 40, 80)
#: missions the paper's Table 6 averages (its 10 executions)
PAPER = 10
TRAITS = ("courage_mean", "fear_mean")


def _points(missions: int, root: int) -> list[tuple[int, int, dict, int]]:
    """(reading, N, parameters, seed) of every mission of the bank."""
    from abm.explore import load_spec

    spec = load_spec("tracking", quick=True)
    conditions = [c for c in spec.conditions() if c["shot_model"] == "eq46"]
    cells = [(r, c) for r in range(len(spec.readings())) for c in conditions]
    seeds = np.random.SeedSequence(root).generate_state(len(cells) * missions, dtype=np.uint64)
    out = []
    for k, (r, c) in enumerate(cells):
        params = {**spec.fixed, **spec.to_params(dict(spec.readings()[r])), **c}
        for j in range(missions):
            out.append((r, c["n_robots"], params, int(seeds[k * missions + j] % 2**62)))
    return out


def _run(chunk: list[tuple[int, int, dict, int]]) -> pd.DataFrame:
    from abm.explore import load_spec
    from abm.studies.check.common import _run_points

    spec = load_spec("tracking", quick=True)
    df = _run_points(spec, [p for *_, p, _ in chunk], [s for *_, s in chunk])
    df["reading"], df["N"] = [r for r, *_ in chunk], [n for _, n, *_ in chunk]
    return df[["reading", "N", *TRAITS]]


def bank(missions: int, root: int = 777, workers: int | None = None) -> pd.DataFrame:
    """``missions`` missions of each reading of the quick space at each Table 6 condition."""
    pts = _points(missions, root)
    size = max(1, len(pts) // (4 * (workers or os.cpu_count() or 1)))
    chunks = [pts[i : i + size] for i in range(0, len(pts), size)]
    with cf.ProcessPoolExecutor(workers) as pool:
        return pd.concat(list(pool.map(_run, chunks)), ignore_index=True)


def _cells(frame: pd.DataFrame):
    """(reading, N, trait, the bank's finite values) of every cell."""
    for (r, n), g in frame.groupby(["reading", "N"]):
        for trait in TRAITS:
            x = pd.to_numeric(g[trait], errors="coerce").to_numpy()
            yield r, n, trait[:-5], x[np.isfinite(x)]


def rates(frame: pd.DataFrame, resamples: int, seed: int = 6) -> pd.DataFrame:
    """The two tests' rejection rates (at 5 %) per reading, N, trait and size."""
    from scipy import stats

    rng = np.random.default_rng(seed)
    rows = []
    for r, n, trait, x in _cells(frame):
        sd = x.std(ddof=1)
        row = {"reading": r, "N": n, "trait": trait, "skew": stats.skew(x), "sd": sd}
        for size in SIZES:
            if PAPER + size > len(x):
                continue
            f = 1 / size + 1 / PAPER
            pick = np.argsort(rng.random((resamples, len(x))), axis=1)[:, : PAPER + size]
            paper, ours = x[pick[:, :PAPER]], x[pick[:, PAPER:]]
            d = ours.mean(axis=1) - paper.mean(axis=1)
            s = ours.std(axis=1, ddof=1)
            with np.errstate(divide="ignore", invalid="ignore"):
                t = np.abs(d) / (s * np.sqrt(f))
            row[f"estimated_r{size}"] = float(np.mean(t > stats.t.ppf(0.975, size - 1)))
            row[f"known_r{size}"] = float(np.mean(np.abs(d) / (sd * np.sqrt(f)) > 1.96))
        rows.append(row)
    out = pd.DataFrame(rows)
    first = ["reading", "N", "trait", "skew", "sd"]
    est = [c for c in out.columns if c.startswith("estimated_")]
    return out[first + est + [c for c in out.columns if c.startswith("known_")]]


#: (r, v) pairs of :func:`independent_rates`: our missions, and the variance's own missions
INDEPENDENT = ((2, 2), (2, 20), (5, 5), (5, 10), (5, 20), (10, 10), (10, 20), (5, 40))


def independent_rates(frame: pd.DataFrame, resamples: int, seed: int = 8) -> pd.DataFrame:
    """The estimated test's rejection rate (at 5 %) with the sd from ``v`` missions disjoint
    from our ``r`` and from the paper's 10: ``d / (s_v sqrt(1/r + 1/10))`` against Student's
    t on ``v - 1`` degrees of freedom (exact for normal missions), per cell and (r, v)."""
    from scipy import stats

    rng = np.random.default_rng(seed)
    rows = []
    for r, n, trait, x in _cells(frame):
        row = {"reading": r, "N": n, "trait": trait, "skew": stats.skew(x)}
        for size, v in INDEPENDENT:
            if PAPER + size + v > len(x):
                continue
            f = 1 / size + 1 / PAPER
            pick = np.argsort(rng.random((resamples, len(x))), axis=1)[:, : PAPER + size + v]
            paper, ours = x[pick[:, :PAPER]], x[pick[:, PAPER : PAPER + size]]
            s = x[pick[:, PAPER + size :]].std(axis=1, ddof=1)
            d = ours.mean(axis=1) - paper.mean(axis=1)
            with np.errstate(divide="ignore", invalid="ignore"):
                t = np.abs(d) / (s * np.sqrt(f))
            row[f"r{size}_v{v}"] = float(np.mean(t > stats.t.ppf(0.975, v - 1)))
        rows.append(row)
    return pd.DataFrame(rows)


def kurtosis_rates(frame: pd.DataFrame, resamples: int, seed: int = 9) -> pd.DataFrame:
    """The estimated test's rate (at 5 %) with its t reference on degrees of freedom
    corrected for the missions' kurtosis: ``var(s^2) / sigma^4 = 2 / (r - 1) + k / r`` for
    excess kurtosis ``k``, so ``nu = 2 / (2 / (r - 1) + k / r)`` (a chi-square matched to the
    variance's variance). ``k`` three ways: the cell's own over the bank (``oracle``: what no
    explorer has), pooled over every cell of the trait (each standardised in its cell), and
    our ``r`` missions' own; per cell and r."""
    from scipy import stats

    rng = np.random.default_rng(seed)
    pooled = {}
    for trait in TRAITS:
        z = [(x - x.mean()) / x.std() for r, n, t, x in _cells(frame) if t == trait[:-5]]
        pooled[trait[:-5]] = float(np.mean(np.concatenate(z) ** 4) - 3)
    rows = []
    for r, n, trait, x in _cells(frame):
        row = {"reading": r, "N": n, "trait": trait, "skew": stats.skew(x),
               "kurtosis": stats.kurtosis(x)}  # fmt: skip
        for size in (5, 10):
            f = 1 / size + 1 / PAPER
            pick = np.argsort(rng.random((resamples, len(x))), axis=1)[:, : PAPER + size]
            paper, ours = x[pick[:, :PAPER]], x[pick[:, PAPER:]]
            d = ours.mean(axis=1) - paper.mean(axis=1)
            with np.errstate(divide="ignore", invalid="ignore"):
                t = np.abs(d) / (ours.std(axis=1, ddof=1) * np.sqrt(f))
                z = (ours - ours.mean(axis=1, keepdims=True)) / ours.std(axis=1, keepdims=True)
                own = np.nan_to_num(np.mean(z**4, axis=1) - 3)
            row[f"t_r{size}"] = float(np.mean(t > stats.t.ppf(0.975, size - 1)))
            for name, k in (("oracle", row["kurtosis"]), ("pooled", pooled[trait]), ("own", own)):
                nu = 2 / (2 / (size - 1) + np.maximum(k, 0.0) / size)
                row[f"{name}_r{size}"] = float(np.mean(t > stats.t.ppf(0.975, nu)))
        rows.append(row)
    return pd.DataFrame(rows)


def bootstrap_rates(
    frame: pd.DataFrame, papers: int = 1500, inner: int = 400, seed: int = 7
) -> pd.DataFrame:
    """For each cell with ``|skew| >= 1``: the estimated test's rate and a bootstrap-t's, its
    reference the 2.5 % and 97.5 % quantiles of ``(mean(o*) - mean(p*)) / (sd(o*) sqrt(f))``
    with ``o*`` (``r``) and ``p*`` (10) drawn with replacement from our ``r`` missions."""
    from scipy import stats

    rng = np.random.default_rng(seed)
    rows = []
    for r, n, trait, x in _cells(frame):
        if abs(stats.skew(x)) < 1:
            continue
        for size in (5, 10, 20):
            f = 1 / size + 1 / PAPER
            hits_t = hits_b = 0
            for _ in range(papers):
                pick = rng.permutation(len(x))
                paper, ours = x[pick[:PAPER]], x[pick[PAPER : PAPER + size]]
                s = ours.std(ddof=1)
                d = ours.mean() - paper.mean()
                t = d / (s * np.sqrt(f)) if s > 0 else np.inf * np.sign(d)
                hits_t += abs(t) > stats.t.ppf(0.975, size - 1)
                o = ours[rng.integers(0, size, (inner, size))]
                p = ours[rng.integers(0, size, (inner, PAPER))]
                with np.errstate(divide="ignore", invalid="ignore"):
                    ts = (o.mean(1) - p.mean(1)) / (o.std(1, ddof=1) * np.sqrt(f))
                ts = ts[np.isfinite(ts)]
                lo, hi = np.quantile(ts, [0.025, 0.975]) if len(ts) else (-np.inf, np.inf)
                hits_b += bool(t < lo or t > hi)
            rows.append({"reading": r, "N": n, "trait": trait, "r": size,
                         "estimated": hits_t / papers,
                         "bootstrap_t": hits_b / papers})  # fmt: skip
    return pd.DataFrame(rows)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--missions", type=int, default=200, help="missions per reading and N")
    ap.add_argument("--resamples", type=int, default=3000, help="papers drawn per cell")
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--bootstrap", action="store_true", help="a bootstrap-t of the skewed cells")
    more = "the variance from missions disjoint from ours"
    ap.add_argument("--independent", action="store_true", help=more)
    more = "the t reference on degrees of freedom corrected for kurtosis"
    ap.add_argument("--kurtosis", action="store_true", help=more)
    args = ap.parse_args()
    frame = bank(args.missions, workers=args.workers)
    table = rates(frame, args.resamples)
    pd.set_option("display.width", 250)
    print(table.round(3).to_string(index=False))
    est = [c for c in table.columns if c.startswith("estimated_")]
    known = [c for c in table.columns if c.startswith("known_")]
    skewed = table["skew"].abs() >= 1
    for name, sel in (("|skew| >= 1", skewed), ("|skew| < 1", ~skewed)):
        print(f"\n{name}: {int(sel.sum())} cells; mean rejection rate by r (nominal 0.05)")
        print(table[sel][est + known].mean().round(3).to_string())
    if args.bootstrap:
        print("\nbootstrap-t of our missions, cells with |skew| >= 1 (nominal 0.05)")
        print(bootstrap_rates(frame).round(3).to_string(index=False))
    if args.independent:
        _print_skewed(
            independent_rates(frame, args.resamples),
            "the variance from v other missions, r ours",
            lambda c: c.startswith("r"),
        )
    if args.kurtosis:
        _print_skewed(
            kurtosis_rates(frame, args.resamples),
            "the t reference on kurtosis-corrected degrees of freedom",
            lambda c: "_r" in c,
        )


def _print_skewed(table: pd.DataFrame, title: str, is_rate) -> None:
    """The skewed cells' rows, then the mean rejection rates of the skewed and other cells."""
    cols = [c for c in table.columns if is_rate(c)]
    skewed = table["skew"].abs() >= 1
    print(f"\n{title} (nominal 0.05)")
    print(table[skewed].round(3).to_string(index=False))
    for name, sel in (("|skew| >= 1", skewed), ("|skew| < 1", ~skewed)):
        print(f"\n{name}: mean rejection rate")
        print(table[sel][cols].mean().round(3).to_string())


if __name__ == "__main__":
    main()
