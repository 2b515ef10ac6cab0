"""Target tracking (sec. 4.5): Tables 6-7, Figures 4-8, huddling and the literal reading.

Every number here comes from :class:`models.tracking.TargetTrackingModel` runs with
explicit seeds; the report shows the paper's value, ours with its spread, and a verdict.
"""

from __future__ import annotations

from functools import partial
from typing import Any

import numpy as np
import pandas as pd

from abm.core.distributions import chi2_sf
from abm.explore import ALPHA, block_test
from abm.fields import gaussian_field
from abm.report import DIFFERS, REPRODUCED, Report, Verdict, subplots
from analysis.check_table import DESCRIPTIVE, check_cell, headline_quotes
from analysis.paper import TABLE6, TABLE7
from models.tracking import TargetTrackingModel

TRAITS = ("courage", "fear", "cooperation")
TRAIT_COLOURS = {"courage": "tab:red", "fear": "tab:blue", "cooperation": "tab:green"}
PAPER_RUNS = 10  # "All the results are obtained through 10 executions"
SNAPSHOT_STEP = 60


#: Steps at which per-step cohesion is also reported (when collected every step).
COHESION_STEPS = (60, 100)
#: Missions per row and seed block (quick, full); every row is run on two disjoint blocks.
MISSIONS = (20, 400)
#: Offset of the second seed block from the first (the blocks' two root seeds).
SECOND_BLOCK = 500_000
#: Table 6's numbers in the family-wise test: cooperation = 1 - courage - fear on every
#: mission, so it is left out as dependent (as abm explore's spec declares it).
TABLE6_TESTED = ("courage", "fear")
UNSETTLED = "unsettled (the blocks disagree)"
NOT_SHOWN = "not shown at this size"
UNDERPOWERED = "under-powered at the quick size"


def run_missions(report: Report, n_runs: int, desc: str, seed0: int = 0, **params: Any):
    """``n_runs`` missions with seeds seed0, seed0+1, ...: one row of metrics each (plus
    nearest-neighbour distance and clusters at :data:`COHESION_STEPS` when every step is
    collected), on the report's engine."""
    seeds = range(seed0, seed0 + n_runs)
    return pd.DataFrame(report.map(partial(mission_row, params=params), seeds, desc=desc))


def mission_row(seed: int, params: dict[str, Any]) -> dict[str, Any]:
    """One mission's row of :func:`run_missions`."""
    model = TargetTrackingModel(**params, rng=seed)
    row = {"seed": seed, **model.run()}
    if params.get("collect_every") == 1:
        df = model.datacollector.get_model_vars_dataframe()
        for t in COHESION_STEPS:
            ok = t < len(df) and df.n_active.iloc[t] >= 2
            row[f"nn_t{t}"] = df.nn_distance.iloc[t] if ok else np.nan
            row[f"clusters_t{t}"] = df.n_clusters.iloc[t] if ok else np.nan
    return row


def ten_run_band(values: pd.Series, size: int = PAPER_RUNS, draws: int = 2000):
    """5-95% range of the mean of ``size`` missions drawn from ours (a bootstrap with a
    fixed generator): the spread a paper-sized sample of our model would show."""
    v = values.dropna().to_numpy()
    if len(v) == 0:
        return float("nan"), float("nan")
    gen = np.random.default_rng(0)
    means = gen.choice(v, size=(draws, size), replace=True).mean(axis=1)
    return float(np.quantile(means, 0.05)), float(np.quantile(means, 0.95))


def one_sided_welch(smaller: pd.Series, larger: pd.Series) -> tuple[float, float, float]:
    """Welch's t test that ``larger`` has the larger mean: (difference of the means, its
    se, one-sided p), missions without the number left out."""
    from scipy import stats  # (0.7-0.9 s to import: only where a report needs it)

    a, b = smaller.dropna().to_numpy(), larger.dropna().to_numpy()
    se = float(np.sqrt(a.var(ddof=1) / len(a) + b.var(ddof=1) / len(b)))
    p = stats.ttest_ind(b, a, equal_var=False, alternative="greater").pvalue
    return float(b.mean() - a.mean()), se, float(p)


def family_test(
    runs: dict[int, pd.DataFrame], paper: dict[int, dict[str, tuple[float, float]]],
    columns: dict[str, str],
) -> tuple[float, int, float]:  # fmt: skip
    """One table's numbers against the paper's 10-mission means, under "our model made the
    paper": the paper's mean of 10 missions then has our missions' variance over 10, so
    the difference's variance is ``s^2 (1/missions + 1/10)``, all of it estimated from ours
    (the two-sample test's pooled variance, as abm explore's ``paper_runs`` takes it;
    docs/explore-test.md). :func:`abm.explore.block_test` per N (the numbers of one N are
    measured on the same missions, their correlation estimated from ours; with one number
    it is Student's t on ``missions - 1`` degrees of freedom), the blocks' chi-squares
    added as :func:`abm.explore.score` adds them. The paper's stated sd does not enter: from
    10 skewed missions it is too noisy to be taken as known (the headline check measured
    the size 0.69-0.79 with it, analysis/headline_check.py). ``columns`` maps a paper
    label to our column. Returns (chi2, dof, p)."""
    total, dof = 0.0, 0
    for n, df in runs.items():
        v = df[[columns[k] for k in columns]].dropna().to_numpy()
        d = v.mean(axis=0) - np.array([paper[n][k][0] for k in columns])
        se = v.std(axis=0, ddof=1) * np.sqrt(1 / len(v) + 1 / PAPER_RUNS)
        corr = np.atleast_2d(np.corrcoef(v, rowvar=False))
        _, q, _ = block_test(d, np.zeros_like(se), se, corr, np.asarray(len(v) - 1.0))
        total, dof = total + float(q), dof + len(columns)
    return total, dof, float(chi2_sf(total, dof))


def family_test_version() -> str:
    """The code the table and number verdicts rest on (:func:`family_test`, :func:`agreed`,
    :func:`ten_run_band`, abm explore's ``block_test``): the headline check's rows hold it
    (analysis/headline_check.py)."""
    import hashlib
    import inspect

    h = hashlib.sha256()
    for fn in (family_test, agreed, ten_run_band, one_sided_welch, block_test):
        h.update(inspect.getsource(fn).encode())
    return h.hexdigest()[:12]


def agreed(verdicts: list[bool]) -> str:
    """The verdict both seed blocks give, or :data:`UNSETTLED`."""
    if all(verdicts):
        return REPRODUCED
    return DIFFERS if not any(verdicts) else UNSETTLED


def quick_mark(report: Report, n_runs: int) -> str:
    """The mark a quick report's verdict carries, empty in the full report."""
    return f"(quick: {n_runs} missions per row) " if report.quick else ""


def trend_verdict(
    sec, report: Report, item: str, paper: str, smaller: pd.Series, larger: pd.Series, n_runs: int
) -> tuple[float, float, float]:
    """A "grows with N" claim as one-sided Welch's test (:func:`one_sided_welch`): reproduced
    when p < ALPHA in the paper's direction, else :data:`NOT_SHOWN`."""
    diff, se, p = one_sided_welch(smaller, larger)
    quotes = headline_quotes(item, report.quick, n_runs, family_test_version(),
                             paper="{what}")  # fmt: skip
    sec.checked(Verdict(
        item, paper, f"difference {diff:.2f} +- {se:.2f} (se), p = {p:.2g}",
        REPRODUCED if p < ALPHA else NOT_SHOWN,
        quick_mark(report, n_runs) + f"one-sided Welch's t, both seed blocks pooled; "
        f"reproduced when p < {ALPHA}",
    ), **check_cell(quotes))  # fmt: skip
    return diff, se, p


def table_verdict(
    sec, report: Report, table: str, blocks: list[dict[int, pd.DataFrame]],
    paper: dict[int, dict[str, tuple[float, float]]], columns: dict[str, str], n_runs: int,
    item: str = "all numbers at once",
) -> list[tuple[float, int, float]]:  # fmt: skip
    """The table's family-wise verdict (:func:`family_test` on each seed block; drawn where
    both agree), or :data:`UNDERPOWERED` in a quick report whose se exceeds the paper's."""
    tests = [family_test(b, paper, columns) for b in blocks]
    verdict = agreed([p >= ALPHA for _, _, p in tests])
    se_paper = {(n, k): paper[n][k][1] / np.sqrt(PAPER_RUNS) for n in paper for k in columns}
    worst = max(
        b[n][columns[k]].std(ddof=1) / np.sqrt(b[n][columns[k]].count()) / se_paper[n, k]
        for b in blocks for n, k in se_paper
    )  # fmt: skip
    if report.quick and worst > 1:
        verdict = UNDERPOWERED
    quotes = headline_quotes(f"{table}, {item}", report.quick, n_runs, family_test_version())
    sec.checked(Verdict(
        f"{table}, {item} (family-wise)",
        "paper's 10-mission means, their noise ours / sqrt(10)",
        "; ".join(f"block {i + 1}: chi2 {c:.1f} on {d} dof, p = {p:.2g}"
                  for i, (c, d, p) in enumerate(tests)),
        verdict,
        quick_mark(report, n_runs) + f"abm.explore.block_test per N, the difference's variance "
        f"s^2 (1/{n_runs} + 1/10) from our missions; consistent when p >= {ALPHA} in both seed "
        f"blocks; our se at most {worst:.2f} x the paper's",
    ), **check_cell(quotes, verdict))  # fmt: skip
    return tests


def run_until(model: TargetTrackingModel, step: int) -> TargetTrackingModel:
    """Advance a model to ``step`` (or its end): ``model.run(step)``, compiled."""
    model.run(max_steps=step)
    return model


def draw_snapshot(ax, model: TargetTrackingModel, title: str) -> None:
    """Base, target field, robots coloured by dominant trait (Figures 5-8)."""
    snap = model.snapshot()
    out = snap[snap.state.isin(["active", "returning"])]
    tx, ty = model.target.real, model.target.imag
    pts = np.vstack([out[["x", "y"]].to_numpy(), [[0.0, 0.0], [tx, ty]]])
    lo, hi = pts.min(axis=0) - 8, pts.max(axis=0) + 8
    xs, ys = np.linspace(lo[0], hi[0], 160), np.linspace(lo[1], hi[1], 160)
    gx, gy = np.meshgrid(xs, ys)
    grid = np.stack([gx.ravel(), gy.ravel()], axis=1)
    field = gaussian_field(grid, np.array([[tx, ty]]), model.target_sigma, model.target_K).reshape(
        gx.shape
    )
    ax.contourf(gx, gy, field, levels=12, cmap="Greys", alpha=0.45)
    ax.plot(0, 0, "ks", ms=9, label="base")
    ax.plot(tx, ty, "k*", ms=15, label="target")
    for trait in TRAITS:
        rows = out[out[list(TRAITS)].idxmax(axis=1) == trait]
        active = rows[rows.state == "active"]
        back = rows[rows.state == "returning"]
        ax.scatter(active.x, active.y, s=28, c=TRAIT_COLOURS[trait], label=f"{trait} (active)")
        ax.scatter(back.x, back.y, s=28, facecolors="none", edgecolors=TRAIT_COLOURS[trait])
    brave = out[out.courageous]
    if len(brave):
        ax.scatter(brave.x, brave.y, s=90, marker="x", c="k", lw=1, label="fixed courageous")
    ax.set_aspect("equal")
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_title(title, fontsize=9)


def reproduce(report: Report) -> None:
    """Add the target-tracking section to the report."""
    sec = report.section("Scenario 3: tracking a target (sec. 4.5, Algorithm 4, Tables 6-7)")
    n_runs = MISSIONS[0] if report.quick else MISSIONS[1]
    sec.text(
        "Calibrated reading (`reading='calibrated'`, see docs/paper-notes.md). The paper "
        f"averages {PAPER_RUNS} missions per row; we run {n_runs} on each of two disjoint seed "
        f"blocks (root seeds {SECOND_BLOCK} apart) and give both means with their se (sd / "
        f"sqrt({n_runs})), the sd over both blocks' missions and the 5-95% range of "
        f"{PAPER_RUNS}-mission means (the spread the paper's own numbers would have if re-run, "
        "by bootstrap). A number is *reproduced* when the paper's value falls inside that "
        "range in both blocks, *differs* when in neither, else *unsettled*. Each table's "
        "verdict is family-wise: all its numbers at once against the paper's 10-mission "
        'means, their noise under "our model made the paper" our missions\' sd / sqrt(10) '
        "(the paper's sd from 10 missions is too noisy to take as known), by abm explore's "
        "test (`abm.explore.block_test` per N, docs/explore-test.md), in each block; beside "
        "it, how often it keeps its truth when our model makes the paper "
        "(`python -m analysis.headline_check`). The trends "
        "with N are one-sided Welch's t tests on N=10 against N=50 (both blocks pooled)."
    )
    _table7(sec, report, n_runs)
    t6 = _table6(sec, report, n_runs)
    _figure4(sec, t6)
    _figure5(sec)
    _figures6to8(sec, report)
    _literal(sec, report, 5 if report.quick else 20)


def run_blocks(report: Report, n_runs: int, desc: str, seed0: int, rows, **params: Any):
    """The missions of every N in ``rows`` on both seed blocks: [{N: frame}, {N: frame}]."""
    return [
        {n: run_missions(report, n_runs, f"{desc} N={n} block {b + 1}", seed0 + b * SECOND_BLOCK,
                         n_robots=n, collect_every=0, **params) for n in rows}
        for b in range(2)
    ]  # fmt: skip


def block_row(blocks: list[dict[int, pd.DataFrame]], n: int, col: str) -> dict[str, float]:
    """Both blocks' mean and se of one number, and the pooled sd and 10-run band."""
    row: dict[str, float] = {}
    for b, runs in enumerate(blocks):
        v = runs[n][col]
        row[f"ours mean {b + 1}"] = v.mean()
        row[f"se {b + 1}"] = v.std(ddof=1) / np.sqrt(v.count())
    both = pd.concat([runs[n][col] for runs in blocks])
    lo, hi = ten_run_band(both)
    return {**row, "ours sd": both.std(ddof=1), "10-run means 5%": lo, "10-run means 95%": hi}


def number_verdict(sec, report, item, p_mean, blocks, n, col, n_runs, fmt) -> None:
    """One paper number against both blocks' 10-run bands (:func:`agreed`)."""
    inside, ours = [], []
    for runs in blocks:
        lo, hi = ten_run_band(runs[n][col])
        inside.append(lo <= p_mean <= hi)
        v = runs[n][col]
        ours.append(f"{v.mean():{fmt}} +- {v.std(ddof=1) / np.sqrt(v.count()):{fmt}} "
                    f"[{lo:{fmt}}, {hi:{fmt}}]")  # fmt: skip
    quotes = headline_quotes(item, report.quick, n_runs, family_test_version())
    why = quick_mark(report, n_runs) + "the paper's mean inside our 10-run band (5-95 %) in "
    word = agreed(inside)
    sec.checked(Verdict(item, f"{p_mean:{fmt}}", " / ".join(ours), word,
                        why + "both seed blocks"), **check_cell(quotes, word))  # fmt: skip


def _table7(sec, report: Report, n_runs: int) -> list[dict[int, pd.DataFrame]]:
    blocks = run_blocks(report, n_runs, "Table 7", 0, TABLE7, shot_model="eq47")
    rows = []
    for n in TABLE7:
        for key, (p_mean, p_sd) in TABLE7[n].items():
            rows.append({"N": n, "metric": key, "paper mean": p_mean, "paper sd": p_sd,
                         "paper se": p_sd / np.sqrt(PAPER_RUNS),
                         **block_row(blocks, n, key)})  # fmt: skip
            number_verdict(sec, report, f"Table 7, N={n}, {key}", p_mean, blocks, n, key,
                           n_runs, ".1f")  # fmt: skip
    sec.text(
        f"**Table 7** (shot model eq. 47, {n_runs} missions per row and block): location "
        "error of the best robot, mission time, and mean location error over all shot "
        "robots; block 1 seeds from 0, block 2 from "
        f"{SECOND_BLOCK}."
    )
    sec.table(rows, floatfmt=".2f")
    table_verdict(sec, report, "Table 7", blocks, TABLE7, {k: k for k in TABLE7[10]}, n_runs)
    errors = {k: k for k in ("best_location_error", "mean_location_error")}
    table_verdict(sec, report, "Table 7", blocks, TABLE7, errors, n_runs,
                  "location errors only")  # fmt: skip
    pooled = {n: pd.concat([b[n] for b in blocks]) for n in TABLE7}
    trend_verdict(sec, report, "Mission time grows with N (Table 7, N=10 vs 50)",
                  "93.3 < 322.5", pooled[10].total_time, pooled[50].total_time, n_runs)  # fmt: skip
    trend_verdict(sec, report, "Best location error falls with N (Table 7, N=10 vs 50)",
                  "12.2 > 8.4", pooled[50].best_location_error,
                  pooled[10].best_location_error, n_runs)  # fmt: skip
    return blocks


def _table6(sec, report: Report, n_runs: int) -> dict[int, pd.DataFrame]:
    blocks = run_blocks(report, n_runs, "Table 6", 10_000, TABLE6, shot_model="eq46")
    res = {n: pd.concat([b[n] for b in blocks], ignore_index=True) for n in TABLE6}
    # cohesion needs every step collected: fewer, costlier missions
    n_hud = 8 if report.quick else 20
    hud_runs = {
        n: run_missions(
            report,
            n_hud,
            f"huddling N={n}",
            n_robots=n,
            shot_model="eq46",
            collect_every=1,
            seed0=10_000,
        )
        for n in TABLE6
    }
    rows = []
    for n in TABLE6:
        for trait in TRAITS:
            p_mean, p_sd = TABLE6[n][trait]
            rows.append({"N": n, "trait": trait, "paper mean": p_mean, "paper sd": p_sd,
                         "paper se": p_sd / np.sqrt(PAPER_RUNS),
                         **block_row(blocks, n, f"{trait}_mean"),
                         "ours sd over robots": res[n][f"{trait}_std"].mean()})  # fmt: skip
        coop = TABLE6[n]["cooperation"][0]
        number_verdict(sec, report, f"Table 6, N={n}, cooperation", coop, blocks, n,
                       "cooperation_mean", n_runs, ".3f")  # fmt: skip
    sec.text(
        f"**Table 6** (shot model eq. 46, {n_runs} missions per row and block, block 1 seeds "
        f"from 10000, block 2 from {10_000 + SECOND_BLOCK}): traits of every robot just "
        "before it was shot (or at the end), averaged over robots; 'sd over robots' is the "
        "within-mission spread, as the paper's columns read; 'ours sd' is over missions. "
        "The paper's sd is read as over its 10 missions (docs/paper-notes.md); the family-wise "
        "test takes the paper's noise from ours and leaves cooperation out (1 - courage - fear "
        "on every mission)."
    )
    sec.table(rows, floatfmt=".3f")
    table_verdict(sec, report, "Table 6", blocks, TABLE6, {t: f"{t}_mean" for t in TABLE6_TESTED},
                  n_runs)  # fmt: skip
    largest = all(
        res[n].cooperation_mean.mean() > max(res[n].courage_mean.mean(), res[n].fear_mean.mean())
        for n in (20, 30)
    )
    sec.verdict("Cooperation is the largest trait for N >= 20 (eq. 46)", "yes", str(largest),
                largest, **DESCRIPTIVE)  # fmt: skip
    c = {n: res[n].cooperation_mean.mean() for n in res}
    rising, dip = c[10] < c[20] < c[30], c[10] > c[20] < c[30]
    sec.verdict(
        "Cooperation vs N (eq. 46)",
        "0.72, 0.52, 0.56 (not monotone)",
        ", ".join(f"{c[n]:.2f}" for n in res),
        dip,
        "reproduced when ours dips at N = 20 as the paper's does: "
        + ("ours rises with N" if rising else "ours dips" if dip else "ours does not dip"),
        **DESCRIPTIVE,
    )
    # the last robots are more courageous (sec. 4.5, after Figure 5, under eq. 46)
    df = res[20]
    left = {k: df[f"courage_left_{k}"].mean() for k in (1, 2, 10)}
    sec.verdict(
        "The last robots attack more directly (courage of the last 1-2 vs 10 left, N=20)",
        "more courageous when few are left",
        f"{left[1]:.3f} / {left[2]:.3f} vs {left[10]:.3f}",
        min(left[1], left[2]) > left[10],
        "mean courage of the active robots when 1, 2 and 10 are left (eq. 46)",
        **DESCRIPTIVE,
    )
    nn = {n: hud_runs[n].nn_distance_mean.mean() for n in res}
    clusters = {n: hud_runs[n].n_clusters_mean.mean() for n in res}
    hud = [
        {"N": n, "NN distance, mission average": nn[n], "clusters, mission average": clusters[n],
         **{f"NN distance at step {t}": hud_runs[n][f"nn_t{t}"].mean() for t in COHESION_STEPS},
         **{f"clusters at step {t}": hud_runs[n][f"clusters_t{t}"].mean()
            for t in COHESION_STEPS}}
        for n in res
    ]  # fmt: skip
    sec.text(
        f"**Huddling** under eq. (46), {n_hud} missions per N: mean nearest-neighbour "
        "distance of the active robots "
        "and clusters (connected components of robots closer than 2 sigma_R = 8), averaged "
        "over each mission's steps with two or more robots out, and at fixed steps. The "
        "mission average includes the launch phase and the last few stragglers."
    )
    sec.table(hud, floatfmt=".3f")
    nn60 = hud_runs[20]["nn_t60"].mean()
    sec.verdict(
        "Robots huddle in one tight group (eq. 46)",
        "one big group",
        f"NN {nn60:.2f} at step 60, {nn[20]:.2f} mission average; {clusters[20]:.2f} clusters "
        "(N=20)",
        nn60 < 1.0 and clusters[20] < 1.5,
        "one cluster with sub-unit spacing",
        **DESCRIPTIVE,
    )
    return res


def _figure4(sec, t6: dict[int, pd.DataFrame]) -> None:
    model = TargetTrackingModel(n_robots=20, shot_model="eq46", collect_every=1, rng=10_000)
    model.run()
    active_steps = {
        r.unique_id: (r.shot_step or model.steps) - (r.launch_step or 0) for r in model.robots
    }
    robot = max(active_steps, key=active_steps.get)
    hist = model.robot_history(robot)
    hist = hist[hist.state == "active"]
    fig, (ax1, ax2) = subplots(2, 1, figsize=(8, 5.5), sharex=True)
    for trait in TRAITS:
        ax1.plot(hist.index, hist[trait], color=TRAIT_COLOURS[trait], label=trait)
    ax1.set_ylabel("trait")
    ax1.legend(ncol=3)
    ax2.plot(hist.index, hist.utility, color="k", lw=0.8)
    ax2.set_ylabel("U(s, gamma, a_k) of the action taken")
    ax2.set_xlabel("step")
    sec.figure(
        fig,
        "tracking_figure4",
        f"Figure 4: traits and utility of one robot (robot {robot}, the longest-lived, "
        "N=20, eq. 46, seed 10000) while it searches.",
    )
    final = hist.iloc[-1]
    tail = hist[list(TRAITS)].tail(50)
    wobble = float((tail.max() - tail.min()).max())
    sec.verdict(
        "Figure 4: traits settle to a steady state",
        "converge (robot becomes fearful)",
        f"final courage/fear/cooperation {final.courage:.2f}/{final.fear:.2f}/"
        f"{final.cooperation:.2f}; last-50-step range {wobble:.3f}",
        wobble < 0.05,
        "steady when the last-50-step range of every trait is below 0.05; which trait wins "
        "depends on the run",
        **DESCRIPTIVE,
    )


def _figure5(sec) -> None:
    model = run_until(
        TargetTrackingModel(n_robots=20, shot_model="eq46", collect_every=0, rng=10_001),
        SNAPSHOT_STEP,
    )
    fig, ax = subplots(figsize=(6, 6))
    draw_snapshot(ax, model, f"N=20, eq. 46, step {model.steps}")
    ax.legend(fontsize=7, loc="best")
    sec.figure(
        fig,
        "tracking_figure5",
        "Figure 5: the swarm at step 60 (eq. 46): robots filled by dominant trait while "
        "active, hollow while returning; grey: the target's field.",
    )


def _figures6to8(sec, report: Report) -> None:
    n_reps = 10 if report.quick else 40
    fig, axes = subplots(1, 3, figsize=(15, 5))
    rows = []
    for ax, k in zip(axes, (2, 5, 10), strict=True):
        stats = []
        for seed in report.progress(range(20_000, 20_000 + n_reps), desc=f"Figures 6-8 k={k}"):
            model = run_until(
                TargetTrackingModel(
                    n_robots=20, n_courageous=k, shot_model="eq47-10pct", collect_every=0, rng=seed
                ),
                SNAPSHOT_STEP,
            )
            obs = model.observe()
            stats.append({"n_clusters": obs["n_clusters"],
                          "largest_cluster_fraction": obs["largest_cluster_fraction"],
                          "spread": obs["spread"], "n_active": obs["n_active"]})  # fmt: skip
            if seed == 20_000:
                draw_snapshot(ax, model, f"{k} of 20 fixed courageous, eq. 47 x 10%, step 60")
        s = pd.DataFrame(stats).mean()
        rows.append({"courageous": k, **s.to_dict()})
    axes[0].legend(fontsize=7)
    sec.figure(
        fig,
        "tracking_figures6to8",
        "Figures 6-8: 2, 5 and 10 of 20 robots fixed courageous (crosses), shot model "
        "10% of eq. 47, at step 60.",
    )
    df = pd.DataFrame(rows)
    sec.text(
        f"Cohesion at step 60 over {n_reps} missions per setting (clusters: robots within "
        "2 sigma_R = 8 linked; spread: mean distance to the centroid). The full curve over "
        "0..20 courageous robots is in the resilience section."
    )
    sec.table(df, floatfmt=".2f")
    frac = df.largest_cluster_fraction.to_numpy()
    sec.verdict(
        "Figures 6-8: the group breaks up as courageous robots are added",
        "intact at 2, breaking at 5, broken at 10",
        "largest-cluster fraction " + " / ".join(f"{f:.2f}" for f in frac),
        bool(frac[0] > frac[1] > frac[2]),
        "reproduced only if the largest cluster shrinks steadily from 2 to 5 to 10",
        **DESCRIPTIVE,
    )


def _literal(sec, report: Report, n_runs: int) -> None:
    rows = []
    for reading in ("calibrated", "literal"):
        for shot in ("eq46", "eq47"):
            df = run_missions(report, n_runs, f"{reading} {shot}", n_robots=20, shot_model=shot,
                              reading=reading, collect_every=0, seed0=30_000)  # fmt: skip
            rows.append({
                "reading": reading, "shot model": shot,
                "robots shot": df.n_shot.mean(), "capped (never shot)": df.n_capped.mean(),
                "best error": df.best_location_error.mean(),
                "mean error": df.mean_location_error.mean(),
                "total time": df.total_time.mean(),
                "courage": df.courage_mean.mean(), "cooperation": df.cooperation_mean.mean(),
            })  # fmt: skip
    df = pd.DataFrame(rows)
    sec.text(
        f"**The literal reading** (eq. 41-46 as printed: raw reward magnitudes, eq. 45's "
        f"denominator, shot probability from the gradient form of eq. 46-47), N=20, {n_runs} "
        "missions each, against the calibrated one:"
    )
    sec.table(df, floatfmt=".2f")
    lit = df[df.reading == "literal"]
    fails = bool((lit["capped (never shot)"] > 0.5).any() or (lit["mean error"] > 30).any())
    sec.verdict(
        "Literal eq. 46-47 gradient forms locate the target",
        "errors ~8-17",
        "mean error "
        + ", ".join(f"{v:.1f}" for v in lit["mean error"])
        + "; capped "
        + ", ".join(f"{v:.1f}" for v in lit["capped (never shot)"]),
        not fails,
        "the gradient vanishes at the target and is largest on the field's flanks, so the "
        "literal shot model shoots robots far from the target or never",
        **DESCRIPTIVE,
    )


#: expected seconds (quick, full), measured; they only order abm.report's work
reproduce.cost = (2.7, 12.3)  # type: ignore[attr-defined]
