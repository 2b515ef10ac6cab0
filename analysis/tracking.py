"""Target tracking (sec. 4.5): Tables 6-7, Figures 4-8, huddling and the literal reading.

Every number here comes from :class:`models.tracking.TargetTrackingModel` runs with
explicit seeds; the report shows the paper's value, ours with its spread, and a verdict.
"""

from __future__ import annotations

from functools import partial
from typing import Any

import numpy as np
import pandas as pd

from abm.fields import gaussian_field
from abm.report import Report, subplots
from models.tracking import TargetTrackingModel

#: Table 6 (eq. 46): N -> trait -> (mean, sd).
TABLE6 = {
    10: {"courage": (0.1648, 0.1377), "fear": (0.1158, 0.1435), "cooperation": (0.7194, 0.2743)},
    20: {"courage": (0.2451, 0.1006), "fear": (0.2381, 0.1713), "cooperation": (0.5167, 0.2316)},
    30: {"courage": (0.1299, 0.0930), "fear": (0.3066, 0.1827), "cooperation": (0.5636, 0.1692)},
}
#: Table 7 (eq. 47): N -> metric -> (mean, sd).
TABLE7 = {
    10: {"best_location_error": (12.2, 6.5201), "total_time": (93.3, 55.6698),
         "mean_location_error": (17.3810, 7.7339)},
    20: {"best_location_error": (9.588, 3.8975), "total_time": (136.1, 45.4715),
         "mean_location_error": (15.5337, 5.4713)},
    50: {"best_location_error": (8.4136, 3.9315), "total_time": (322.5, 117.874),
         "mean_location_error": (15.3012, 5.5135)},
}  # fmt: skip
TRAITS = ("courage", "fear", "cooperation")
TRAIT_COLOURS = {"courage": "tab:red", "fear": "tab:blue", "cooperation": "tab:green"}
PAPER_RUNS = 10  # "All the results are obtained through 10 executions"
SNAPSHOT_STEP = 60


#: Steps at which per-step cohesion is also reported (when collected every step).
COHESION_STEPS = (60, 100)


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
    n_runs = 20 if report.quick else 100
    sec.text(
        "Calibrated reading (`reading='calibrated'`, see docs/paper-notes.md). The paper "
        f"averages {PAPER_RUNS} missions per row; we run {n_runs} and give, besides mean and "
        f"sd over missions, the 5-95% range of {PAPER_RUNS}-mission means (the spread the "
        "paper's own numbers would have if re-run, by bootstrap). A verdict is "
        "*reproduced* when the paper's value falls inside that range."
    )
    _table7(sec, report, n_runs)
    t6 = _table6(sec, report, n_runs)
    _figure4(sec, t6)
    _figure5(sec)
    _figures6to8(sec, report)
    _literal(sec, report, 5 if report.quick else 20)


def _table7(sec, report: Report, n_runs: int) -> dict[int, pd.DataFrame]:
    res = {
        n: run_missions(
            report, n_runs, f"Table 7 N={n}", n_robots=n, shot_model="eq47", collect_every=0
        )
        for n in TABLE7
    }
    rows = []
    for n, df in res.items():
        for key, (p_mean, p_sd) in TABLE7[n].items():
            lo, hi = ten_run_band(df[key])
            rows.append({"N": n, "metric": key, "paper mean": p_mean, "paper sd": p_sd,
                         "ours mean": df[key].mean(), "ours sd": df[key].std(ddof=1),
                         "10-run means 5%": lo, "10-run means 95%": hi})  # fmt: skip
            sec.verdict(
                f"Table 7, N={n}, {key}",
                f"{p_mean:.1f}",
                f"{df[key].mean():.1f} [{lo:.1f}, {hi:.1f}]",
                lo <= p_mean <= hi,
            )
    sec.text(
        f"**Table 7** (shot model eq. 47, {n_runs} missions per row): location error of the "
        "best robot, mission time, and mean location error over all shot robots."
    )
    sec.table(rows, floatfmt=".2f")
    t = {n: res[n].total_time.mean() for n in res}
    best = {n: res[n].best_location_error.mean() for n in res}
    sec.verdict(
        "Mission time grows with N (Table 7)",
        "93 < 136 < 322",
        " < ".join(f"{t[n]:.0f}" for n in res),
        t[10] < t[20] < t[50],
    )
    sec.verdict(
        "Best location error falls with N (Table 7)",
        "12.2 > 8.4 (N=10 vs 50)",
        f"{best[10]:.1f} vs {best[50]:.1f}",
        best[50] < best[10],
    )
    return res


def _table6(sec, report: Report, n_runs: int) -> dict[int, pd.DataFrame]:
    res = {
        n: run_missions(
            report,
            n_runs,
            f"Table 6 N={n}",
            n_robots=n,
            shot_model="eq46",
            collect_every=0,
            seed0=10_000,
        )
        for n in TABLE6
    }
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
    for n, df in res.items():
        for trait in TRAITS:
            p_mean, p_sd = TABLE6[n][trait]
            col = df[f"{trait}_mean"]
            lo, hi = ten_run_band(col)
            rows.append({"N": n, "trait": trait, "paper mean": p_mean, "paper sd": p_sd,
                         "ours mean": col.mean(), "ours sd over robots": df[f"{trait}_std"].mean(),
                         "10-run means 5%": lo, "10-run means 95%": hi})  # fmt: skip
        coop = df.cooperation_mean
        lo, hi = ten_run_band(coop)
        sec.verdict(
            f"Table 6, N={n}, cooperation",
            f"{TABLE6[n]['cooperation'][0]:.2f}",
            f"{coop.mean():.2f} [{lo:.2f}, {hi:.2f}]",
            lo <= TABLE6[n]["cooperation"][0] <= hi,
        )
    sec.text(
        f"**Table 6** (shot model eq. 46, {n_runs} missions per row): traits of every robot "
        "just before it was shot (or at the end), averaged over robots; 'sd over robots' is "
        "the within-mission spread, as the paper's columns read."
    )
    sec.table(rows, floatfmt=".3f")
    largest = all(
        res[n].cooperation_mean.mean() > max(res[n].courage_mean.mean(), res[n].fear_mean.mean())
        for n in (20, 30)
    )
    sec.verdict("Cooperation is the largest trait for N >= 20 (eq. 46)", "yes", str(largest),
                largest)  # fmt: skip
    c = {n: res[n].cooperation_mean.mean() for n in res}
    rising = c[10] < c[20] < c[30]
    sec.verdict(
        "Cooperation vs N (eq. 46)",
        "0.72, 0.52, 0.56 (not monotone)",
        ", ".join(f"{c[n]:.2f}" for n in res),
        False,
        "ours rises with N" if rising else "ours is not monotone either",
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
    )


#: expected seconds (quick, full), measured; they only order abm.report's work
reproduce.cost = (2.7, 5.5)  # type: ignore[attr-defined]
