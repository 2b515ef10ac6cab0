"""The compiled end-of-mission summary and the shot log (issue 20, round 3).

``mission_metrics`` is one compiled pass (kernel.mission_summary); these tests hold it to
the numpy formulas it replaced, value for value and bit for bit, on missions of several
readings and sizes, and on the edge cases (no shot, nobody launched, no huddled row).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from abm.swarm import COHESION_MEASURES
from models.tracking import Reading, TargetTrackingModel
from models.tracking import kernel as K
from models.tracking.agents import TRAIT_NAMES


def numpy_metrics(model: TargetTrackingModel) -> dict:
    """mission_metrics as numpy computes it from model.shots, the swarm and the collector."""
    errors = [abs(s["x"] + 1j * s["y"] - model.target) for s in model.shots]
    sw, dc = model.swarm, model.datacollector
    launched = sw.log[:, K.L_LAUNCH] >= 0
    logged = ~np.isnan(sw.shot_traits[:, :1])
    rows = np.where(logged, sw.shot_traits, sw.traits)[launched]
    out = {
        "best_location_error": min(errors) if errors else math.nan,
        "mean_location_error": float(np.mean(errors)) if errors else math.nan,
        "total_time": model.total_time if model.total_time is not None else model.steps,
    }
    for k, name in enumerate(TRAIT_NAMES):
        col = rows[:, k]
        out[f"{name}_mean"] = float(col.mean()) if len(col) else math.nan
        out[f"{name}_std"] = float(col.std()) if len(col) else math.nan
    huddled = dc.model_column("n_active") >= 2
    for key in COHESION_MEASURES:
        vals = dc.model_column(key)[huddled]
        out[f"{key}_mean"] = float(np.mean(vals)) if len(vals) else math.nan
    out["n_shot"] = len(model.shots)
    out["n_capped"] = int(sw.log[:, K.L_CAPPED].sum())
    out["n_never_launched"] = model.n_robots - int(launched.sum())
    for left in (1, 2, 10):
        out[f"courage_left_{left}"] = (
            float(sw.courage_left[left]) if left <= model.n_robots else math.nan
        )
    out["target_distance"] = abs(model.target - model.base)
    out["target_sigma"] = model.target_sigma
    return out


def same(a: dict, b: dict) -> bool:
    """Equal keys in the same order and equal values to the bit (NaN equal to NaN)."""
    return list(a) == list(b) and all(
        type(a[k]) is type(b[k]) and (a[k] == b[k] or (a[k] != a[k] and b[k] != b[k])) for k in a
    )


CASES = [
    {"n_robots": 20, "shot_model": "eq47", "collect_every": 0},
    {"n_robots": 20, "shot_model": "eq47"},
    {"n_robots": 50, "shot_model": "eq46", "n_courageous": 5},
    {"n_robots": 10, "shot_model": "eq47-10pct", "reading": "literal", "collect_every": 3},
    {"n_robots": 200, "shot_model": "eq47", "max_seconds": 40, "collect_every": 2},  # capped
    {"n_robots": 1, "shot_model": "eq47"},
]


@pytest.mark.parametrize("case", CASES)
def test_compiled_metrics_are_numpys_to_the_bit(case):
    for seed in range(8):
        model = TargetTrackingModel(rng=seed, **case)
        mine = model.run()
        assert same(mine, numpy_metrics(model)), (case, seed)


def test_metrics_mid_mission_and_before_any_step():
    model = TargetTrackingModel(n_robots=12, shot_model="eq47", rng=3)
    assert same(model.mission_metrics(), numpy_metrics(model))  # nobody launched, no shot
    assert math.isnan(model.mission_metrics()["best_location_error"])
    assert model.mission_metrics()["n_never_launched"] == 12
    for _ in range(30):
        model.step()
        assert same(model.mission_metrics(), numpy_metrics(model))


def test_shot_log_reads_as_the_shot_dicts_on_both_paths():
    run = TargetTrackingModel(n_robots=20, shot_model="eq47", reading=Reading(shielding=0.3), rng=5)
    run.run()
    stepped = TargetTrackingModel(
        n_robots=20, shot_model="eq47", reading=Reading(shielding=0.3), rng=5
    )
    seen = []
    while stepped.running:
        stepped.step()
        seen.append(len(stepped.shots))  # read while the mission goes on
    assert run.shots == stepped.shots
    assert seen == sorted(seen) and seen[-1] == len(run.shots) == run.metrics()["n_shot"] > 0
    for shot in run.shots:
        robot = run.robots[shot["robot"] - 1]
        assert shot["step"] == robot.shot_step
        assert shot["error"] == abs(robot.estimate - run.target)
        assert [shot[name] for name in TRAIT_NAMES] == robot.traits_at_shot.tolist()


def test_choosing_no_courageous_robot_draws_nothing():
    # the model skips rng.choice(n, 0) (it draws nothing): the streams stay the same
    for n in (1, 20, 500):
        rng = np.random.default_rng(9)
        rng.choice(n, 0, replace=False)
        assert rng.random() == np.random.default_rng(9).random()
    a = TargetTrackingModel(n_robots=20, n_courageous=0, rng=4)
    first = {"courageous_pick": "first"}
    b = TargetTrackingModel(n_robots=20, n_courageous=0, rng=4, reading=first)
    assert a.traits.tolist() == b.traits.tolist()
    assert a.rng.random() == b.rng.random()


def test_mission_summary_edge_cases():
    n = 4
    table = np.zeros((n, K.N_COLUMNS))
    log = np.full((n, K.N_LOG), -1, dtype=np.int64)
    log[:, K.L_CAPPED] = 0
    shot_traits = np.full((n, 3), math.nan)
    out = np.zeros(K.N_SUMMARY)
    # the collector's rows: n_active in column 4, the cohesion measures in columns 0-3
    active, cohesion = 4, np.arange(4, dtype=np.int64)
    K.mission_summary(table, log, shot_traits, np.zeros((n, 3), np.int64), 0, 1.0, 2.0,
                      np.zeros((0, 5)), active, cohesion, out)  # fmt: skip
    assert np.isnan(out[: K.S_N_CAPPED]).all()
    assert out[K.S_N_CAPPED] == out[K.S_N_LAUNCHED] == 0
    # one launched robot, shot at (4, 6): error 5 from (1, 2); traits logged with the shot
    log[2, K.L_LAUNCH] = 1
    log[1, K.L_CAPPED] = 1
    table[2, K.C_EST_X], table[2, K.C_EST_Y] = 4.0, 6.0
    shot_traits[2] = (0.5, 0.25, 0.25)
    table[2, :3] = (0.1, 0.8, 0.1)
    shots = np.array([[2, 5, 1]] + [[0, 0, 0]] * (n - 1), dtype=np.int64)
    rows = np.array([[9.0] * 4 + [0.0], [1.0] * 4 + [2.0], [2.0] * 4 + [3.0]])
    K.mission_summary(table, log, shot_traits, shots, 1, 1.0, 2.0, rows, active, cohesion, out)
    assert out[K.S_BEST] == out[K.S_MEAN_ERR] == 5.0
    assert out[K.S_TRAITS : K.S_COHESION].tolist() == [0.5, 0.0, 0.25, 0.0, 0.25, 0.0]
    assert out[K.S_COHESION : K.S_N_CAPPED].tolist() == [1.5] * 4
    assert out[K.S_N_CAPPED] == out[K.S_N_LAUNCHED] == 1
