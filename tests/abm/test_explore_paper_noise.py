"""The paper's noise per reading (``Target.paper_runs``): when the paper's number is one
run of a model like ours, under reading j its noise is reading j's own run-to-run spread,
and the test keeps its size whatever the readings' scales."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from scipy.stats import binomtest, chi2, norm, ttest_ind

from abm.errors import UsageError
from abm.explore import (
    ExploreSpec,
    Target,
    block_test,
    moderated_se,
    paper_noise,
    pooled_with_paper,
    read_targets,
    score,
)

ALPHA = 0.05


def _size_holds(rejected: np.ndarray, level: float = 0.999) -> tuple[float, bool]:
    """The rejection rate and whether its Clopper-Pearson interval holds ALPHA."""
    k, n = int(rejected.sum()), rejected.size
    ci = binomtest(k, n).proportion_ci(confidence_level=level, method="exact")
    return k / n, ci.low <= ALPHA <= ci.high


def _one_run(se: float = 1.0, runs: int | None = 1, resolution: float = 1e-9) -> Target:
    return Target("T", "y", "y", 0.0, se, paper_runs=runs, resolution=resolution)


@pytest.mark.parametrize("r", [2, 3, 10])
def test_a_paper_of_one_run_tested_with_its_readings_own_noise_has_the_nominal_size(r):
    # exact case: runs ~ N(0, sigma^2), the paper one run of the same reading; the
    # statistic is the two-sample prediction t = d / (s sqrt(1/r + 1)) on r - 1 dof
    replicates, sigma = 8000, 3.0
    rng = np.random.default_rng(100 + r)
    x = rng.normal(0.0, sigma, size=(replicates, r))
    paper = rng.normal(0.0, sigma, size=replicates)
    se, dof = moderated_se(x.std(axis=1, ddof=1), np.full(replicates, r), np.zeros(1), np.zeros(1))
    known, est = paper_noise([_one_run(se=sigma / 5)], se[:, None], np.full((replicates, 1), r))
    assert est[:, 0] == pytest.approx(x.std(axis=1, ddof=1) * math.sqrt(1 / r + 1))
    assert (known == 1e-9).all()  # the stated se (sigma / 5) is not used
    d = (x.mean(axis=1) - paper)[:, None]
    _, q, nu = block_test(d, known, est, np.eye(1), dof)
    assert nu == pytest.approx(np.full(replicates, r - 1), rel=1e-6)
    rate, ok = _size_holds(chi2.sf(q, 1) < ALPHA)
    assert ok, rate
    # the same papers against a stated se 5x too small (zero-sum's eta = 1 se against an
    # eta = 0.1 truth): far too many rejections
    known, est = paper_noise([_one_run(se=sigma / 5, runs=None)], se[:, None], r)
    _, q, _ = block_test(d, known, est, np.eye(1), dof)
    assert float((chi2.sf(q, 1) < ALPHA).mean()) > 3 * ALPHA  # 0.20 at r = 2, 0.57 at 10


def test_a_paper_mean_of_ten_runs_keeps_its_size_at_every_r_and_a_wrong_stated_se_does_not():
    # exact case: the paper's number the mean of m = 10 runs of the truth (Table 7's 10
    # missions), ours of r; declared (paper_runs = 10) the statistic is the two-sample t,
    # d / (s sqrt(1/r + 1/m)) on r - 1 dof, at every r. The same papers against a stated
    # se that is another sd over sqrt(m) (the paper's own, half the truth's): the test is
    # right only while our error dominates, and rejects more the more runs we make (the
    # pattern of the report's checks: full worse than quick)
    replicates, sigma, m = 8000, 2.0, 10
    rng = np.random.default_rng(41)
    rates = {}
    for r in (2, 10, 40, 200):
        x = rng.normal(0.0, sigma, size=(replicates, r))
        paper = rng.normal(0.0, sigma, size=(replicates, m)).mean(axis=1)
        d = (x.mean(axis=1) - paper)[:, None]
        s = x.std(axis=1, ddof=1)
        se, dof = moderated_se(s, np.full(replicates, r), np.zeros(1), np.zeros(1))
        n = np.full((replicates, 1), r)
        known, est = paper_noise([_one_run(se=sigma / 2 / math.sqrt(m), runs=m)], se[:, None], n)
        assert est[:, 0] == pytest.approx(s * math.sqrt(1 / r + 1 / m))
        _, q, nu = block_test(d, known, est, np.eye(1), dof)
        assert nu == pytest.approx(np.full(replicates, r - 1), rel=1e-6)
        rate, ok = _size_holds(chi2.sf(q, 1) < ALPHA)
        assert ok, (r, rate)
        stated = _one_run(se=sigma / 2 / math.sqrt(m), runs=None)
        known, est = paper_noise([stated], se[:, None], n)
        _, q, _ = block_test(d, known, est, np.eye(1), dof)
        rates[r] = float((chi2.sf(q, 1) < ALPHA).mean())
    # the stated se's variance is a quarter of the paper's: the truth's d has variance
    # sigma^2 (1/r + 1/m), the test gives it sigma^2 (1/r + 1/(4m)); with many runs z-like
    for r in (40, 200):
        inflation = (1 / r + 1 / m) / (1 / r + 1 / (4 * m))  # 2.5 at r = 40, 3.5 at 200
        expected = 2 * norm.sf(norm.isf(ALPHA / 2) / math.sqrt(inflation))  # 0.215, 0.295
        assert rates[r] == pytest.approx(expected, abs=0.02), (r, rates)
    assert ALPHA < rates[10] < rates[40] < rates[200], rates


def _spec(targets: list[Target], readings: int) -> ExploreSpec:
    return ExploreSpec("explore_models:NoisyModel", {"k": list(range(readings))}, dict, targets)


def _tables(papers: np.ndarray, se: float, runs: int | None) -> list[Target]:
    """One table of one number per condition ``c``, the paper's number ``papers[c]``."""
    return [
        Target(f"T{c}", f"y{c}", "y", float(v), se, {"c": c}, paper_runs=runs, resolution=1e-4)
        for c, v in enumerate(papers)
    ]


def test_through_score_a_truths_tables_keep_the_size_with_its_own_noise():
    # 8 readings whose runs spread sigma = 3 (moderated over the 8), 3 runs each, and 150
    # conditions, each its own table: the paper one run of the truth per condition, so one
    # score gives 150 independent tests of the truth; the stated se (1) is another
    # reading's sd, as zero-sum's eta = 1 se is for an eta = 0.1 truth
    readings, conditions, r, sigma, truth = 8, 150, 3, 3.0, 5
    rng = np.random.default_rng(7)
    y = rng.normal(0.0, sigma, size=(r, readings, conditions))
    runs = pd.DataFrame({"run_id": np.arange(y.size), "status": "ok", "y": y.ravel()})
    papers = rng.normal(0.0, sigma, size=conditions)
    rejected = {}
    for declared in (1, None):
        spec = _spec(_tables(papers, 1.0, declared), readings)
        table = score(spec, runs, readings * conditions).set_index("reading")
        rejected[declared] = table.loc[truth, [f"p_t{c}" for c in range(conditions)]] < ALPHA
        if declared:  # the paper's se under each reading: its one run's, and the rounding
            se_ours = table[[f"se_y{c}" for c in range(conditions)]].to_numpy()
            expected = np.sqrt(1e-8 + se_ours**2 * r)
            assert table[[f"se_paper_y{c}" for c in range(conditions)]].to_numpy() == (
                pytest.approx(expected, rel=1e-12)
            )
    rate, ok = _size_holds(rejected[1].to_numpy(), level=0.99)
    assert ok, rate
    assert rejected[None].mean() > 4 * ALPHA, rejected[None].mean()


def test_a_declared_number_needs_its_rounding_and_a_whole_count_of_runs():
    with pytest.raises(UsageError, match="resolution must be in"):
        Target("T", "y", "y", 0.0, 1.0, paper_runs=1)
    with pytest.raises(UsageError, match="paper_runs must be an integer in"):
        Target("T", "y", "y", 0.0, 1.0, paper_runs=0, resolution=0.1)
    with pytest.raises(UsageError, match="resolution must be in"):
        Target("T", "y", "y", 0.0, 1.0, resolution=-1.0)
    # fewer than 2 runs of a reading: its noise cannot be estimated, the stated se counts
    known, est = paper_noise([_one_run(se=0.7)], np.zeros((1, 1)), np.ones((1, 1)))
    assert known[0, 0] == 0.7 and est[0, 0] == 0.0


def test_a_targets_file_keeps_the_specs_declaration(tmp_path):
    spec = _spec([_one_run(se=0.5, resolution=0.01)], 2)
    path = tmp_path / "t.csv"
    path.write_text("table,name,value,se\nMine,y,0.3,0.2\n")
    (t,) = read_targets(spec, path)
    assert (t.table, t.paper, t.se, t.paper_runs, t.resolution) == ("Mine", 0.3, 0.2, 1, 0.01)


def test_the_specs_declare_every_paper_number_as_the_papers_runs():
    # every published number is the mean of the paper's runs of a model like ours (one run
    # of 5000 plays, one run of 100 games, 10 missions; "Table 6 as one run": one mission),
    # so under a reading its noise is that reading's own, plus the paper's printing
    from analysis.readings import (
        ROOM_GAMES_RESOLUTION,
        ROOM_TIME_RESOLUTION,
        TABLE6_ONE_RUN,
        TABLE6_RESOLUTION,
        TABLE7_RESOLUTION,
        leaving_room,
        tracking,
        zero_sum,
    )

    for quick in (True, False):
        zs = zero_sum(quick=quick)
        assert {(t.paper_runs, t.resolution) for t in zs.targets} == {(1, 1e-4 / math.sqrt(12))}
        room = {t.label: (t.paper_runs, t.resolution) for t in leaving_room(quick).targets}
        end = ("walk_trait_walker", "walk_trait_waiter", "walk_trait_middle")
        assert {room.pop(k) for k in end} == {(1, 0.1)}
        assert room == {
            "mean_total_time_mean": (1, ROOM_TIME_RESOLUTION),
            "std_total_time_mean": (1, ROOM_TIME_RESOLUTION),
            "best_games_of_100": (1, ROOM_GAMES_RESOLUTION),
        }
    for quick in (True, False):
        declared = {
            (t.table, t.paper_runs, t.resolution, t.se_dof) for t in tracking(quick).targets
        }
        assert declared == {  # Table 7 states its sd over the 10 missions (9 dof): pooled
            ("Table 7", 10, TABLE7_RESOLUTION, 9),
            ("Table 6", 10, TABLE6_RESOLUTION, None),
            (TABLE6_ONE_RUN, 1, TABLE6_RESOLUTION, None),
        }
    assert all(t.se_dof is None for t in [*zero_sum().targets, *leaving_room().targets])


def test_a_paper_se_estimated_from_its_runs_counts_its_degrees_of_freedom():
    # ours negligible, the paper's se the sd of m = 5 runs: d / s_p is Student's t on 4
    # degrees of freedom, exactly; taken as known (the chi-square) it rejects too often
    replicates, m = 8000, 5
    rng = np.random.default_rng(31)
    ref = rng.normal(0.0, 2.0, size=(replicates, m))
    d = rng.normal(0.0, 2.0, size=(replicates, 1))
    sp = ref.std(axis=1, ddof=1)[:, None]
    tiny, no_dof = np.full((replicates, 1), 1e-9), np.full(replicates, np.inf)
    _, q, nu = block_test(d, sp, tiny, np.eye(1), no_dof, dof_paper=m - 1.0)
    assert nu == pytest.approx(np.full(replicates, m - 1.0), rel=1e-6)
    rate, ok = _size_holds(chi2.sf(q, 1) < ALPHA)
    assert ok, rate
    _, q, _ = block_test(d, sp, tiny, np.eye(1), no_dof)
    assert float((chi2.sf(q, 1) < ALPHA).mean()) > 2 * ALPHA


def _stating_sd(sd: float, m: int = 10) -> Target:
    """The paper's number the mean of ``m`` runs, its se their sd / sqrt(m) (Table 7)."""
    return Target(
        "T", "y", "y", 0.0, sd / math.sqrt(m), paper_runs=m, resolution=1e-9, se_dof=m - 1
    )


def _pooled_test(x: np.ndarray, paper_runs: np.ndarray) -> np.ndarray:
    """The test's p per replicate (rows): our runs ``x``, the paper's mean and stated sd
    from its runs, as score takes them (moderated_se without a prior, pooled_with_paper,
    paper_noise, block_test); one target per replicate along the targets axis."""
    replicates, r = x.shape
    m = paper_runs.shape[1]
    targets = [_stating_sd(float(s), m) for s in paper_runs.std(axis=1, ddof=1)]
    se, dof = moderated_se(x.std(axis=1, ddof=1), np.full(replicates, r), np.zeros(1), np.zeros(1))
    n = np.full((1, replicates), r)
    se, dof = pooled_with_paper(targets, se[None, :], n, dof[None, :])
    assert (dof == r - 1 + m - 1).all()
    known, est = paper_noise(targets, se, n)
    d = (x.mean(axis=1) - paper_runs.mean(axis=1))[:, None]
    _, q, _ = block_test(d, known.T, est.T, np.eye(1), dof[0])
    return chi2.sf(q, 1)


@pytest.mark.parametrize("r", [2, 3, 10])
def test_a_paper_stating_its_runs_sd_is_pooled_as_the_two_sample_t_test(r):
    # exact: Table 7 gives the mean and sd of the paper's 10 missions; under "j made the
    # paper" both are runs of j, so the test is Student's two-sample t with the pooled
    # variance on r + m - 2 degrees of freedom: the same p as scipy's, replicate by replicate
    rng = np.random.default_rng(300 + r)
    x, paper = rng.normal(3.0, 2.0, size=(400, r)), rng.normal(3.0, 2.0, size=(400, 10))
    p = _pooled_test(x, paper)
    assert p == pytest.approx(ttest_ind(x, paper, axis=1).pvalue, rel=1e-9, abs=1e-12)


def test_pooling_the_papers_sd_keeps_the_size_of_a_two_mode_number_at_two_runs():
    # the best robot's location error under the gradient shot form: half the missions
    # below 1, half near 15 (docs/explore-test.md). From 2 runs alone (paper_runs without
    # se_dof) two runs in the low mode give an sd near 0.3 against a paper mean of 10
    # missions near 8: a true reading is rejected in about a quarter of papers; with the
    # paper's sd over its 10 missions pooled in, about the nominal 5 %
    rng = np.random.default_rng(12)

    def draw(size):
        return np.where(rng.random(size) < 0.5, rng.normal(0.5, 0.3, size), rng.normal(15, 5, size))

    x, paper = draw((4000, 2)), draw((4000, 10))
    pooled = float((_pooled_test(x, paper) < ALPHA).mean())
    se, dof = moderated_se(x.std(axis=1, ddof=1), np.full(4000, 2), np.zeros(1), np.zeros(1))
    known, est = paper_noise([_one_run(runs=10)], se[:, None], np.full((4000, 1), 2))
    d = (x.mean(axis=1) - paper.mean(axis=1))[:, None]
    alone = float((chi2.sf(block_test(d, known, est, np.eye(1), dof)[1], 1) < ALPHA).mean())
    assert alone > 0.2 and 0.03 < pooled < 0.065, (alone, pooled)  # 0.26 and 0.042 at 20000


def test_without_a_papers_sd_or_with_one_run_nothing_is_pooled():
    se, n, dof = np.array([[0.5, 0.5, 0.5]]), np.array([[3, 3, 1]]), np.array([[2.0, 2.0, 0.0]])
    targets = [_stating_sd(1.0), _one_run(runs=10), _stating_sd(1.0)]
    pooled, pooled_dof = pooled_with_paper(targets, se, n, dof)
    # the first: (2 * 0.75 + 9 * 1) / 11 pooled from s^2 = 0.5^2 * 3, over sqrt(3)
    assert pooled[0, 0] == pytest.approx(math.sqrt((2 * 0.75 + 9 * 1.0) / 11 / 3))
    assert pooled_dof[0].tolist() == [11.0, 2.0, 0.0]
    assert pooled[0, 1:].tolist() == [0.5, 0.5]  # no sd stated; one run of ours


def test_a_synthetic_paper_states_its_own_runs_sd_where_the_paper_states_one(monkeypatch):
    # abm check's synthetic paper has the paper's shape: a number whose sd the paper states
    # (Table 7) gets the sd of the synthetic paper's own 10 runs / sqrt(10); one that does
    # not keeps the spec's se
    import abm.studies.check.explore as check_explore
    from abm.check import ExploreCheck

    made = []
    real = check_explore._run_points

    def recording(spec, points, seeds):
        out = real(spec, points, seeds)
        made.append(out)
        return out

    monkeypatch.setattr(check_explore, "_run_points", recording)
    stating = _stating_sd(0.25, m=10)
    plain = Target("T", "z", "y", 0.0, 0.25, paper_runs=10, resolution=1e-9)
    spec = ExploreSpec("explore_models:NoisyModel", {"noise": [0.3, 3.0]}, dict, [stating, plain])
    config = ExploreCheck("explore_models:NoisyModel")
    out, _ = check_explore.synthetic_targets(spec, 1, np.random.SeedSequence(4), config)
    runs = pd.concat(made, ignore_index=True)["y"].iloc[:10]
    assert out[0].se == pytest.approx(runs.std(ddof=1) / math.sqrt(10), rel=1e-12)
    assert out[0].se > 0.5  # noise 3: the truth's own spread, not the spec's 0.25
    assert out[1].se == 0.25 and out[0].paper == out[1].paper == pytest.approx(runs.mean())


def test_the_predictive_sd_keeps_the_papers_part_when_its_spread_is_pooled():
    from abm.studies.explore.posterior import predictive_se

    # not pooled (se_pool = se): the reading posterior's sd of our mean plus the paper's part
    post, se, paper = np.array([0.3, 0.5]), np.array([0.5, 0.5]), np.array([0.4, 0.0])
    est = np.sqrt(se**2 + paper**2)
    assert predictive_se(post, se, se, est) == pytest.approx(np.sqrt(post**2 + paper**2))
    # pooled: our sd 10, the paper's runs' sd 1 (Table 7's stated sd much below a
    # reading's own two runs'): the pooled variance is far below ours, and the predictive
    # sd is the posterior's, rescaled, plus the paper's part, never ~0
    se, se_pool = np.array([10.0]), np.array([1.5])
    se_est = np.sqrt(se_pool**2 * (1 + 2 / 10))  # r = 2, paper_runs = 10
    got = predictive_se(np.array([8.0]), se, se_pool, se_est)
    assert got == pytest.approx(np.sqrt((8.0 * 1.5 / 10) ** 2 + se_pool**2 * 2 / 10))
    assert predictive_se(np.array([10.0]), se, se_pool, se_est) == pytest.approx(se_est)
    assert predictive_se(np.array([0.0]), np.array([0.0]), np.array([0.0]), np.array([0.2])) == 0.2
