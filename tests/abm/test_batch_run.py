"""Every installed scenario also runs unchanged under Mesa's own ``batch_run``, seeded with
explicit ``rng=[...]``: the convention researchers already know keeps working."""

from __future__ import annotations

import multiprocessing

import mesa
import pandas as pd
import pytest

from abm.scenarios import load_scenario, scenario_names

#: A tiny design per scenario (a few steps). batch_run iterates any list, tuple or set
#: value, so a tuple-valued parameter held fixed must be wrapped in a list: [(10, 40)].
TINY: dict[str, dict] = {
    "zero-sum": {"n_iterations": 30, "eta": [0.1, 1.0]},
    "leaving-room": {"n_games": 2, "max_seconds": 40, "eta": [0.01, 0.1]},
    "tracking": {"n_robots": 4, "n_courageous": [0, 2], "max_seconds": 40},
    "foraging": {"n_robots": 5, "n_steps": 20, "risk": [0.0, 0.5]},
}
SEEDS = [3, 4]
MAX_STEPS = 100


@pytest.fixture(autouse=True)
def keep_start_method():
    """batch_run sets the multiprocessing start method to spawn globally; put it back."""
    before = multiprocessing.get_start_method(allow_none=True)
    yield
    multiprocessing.set_start_method(before, force=True)


def _batch(model_cls, params) -> pd.DataFrame:
    rows = mesa.batch_run(
        model_cls,
        params,
        number_processes=1,
        data_collection_period=-1,
        max_steps=MAX_STEPS,
        display_progress=False,
        rng=SEEDS,
    )
    return pd.DataFrame(rows)


@pytest.mark.parametrize("name", scenario_names())
def test_scenario_runs_under_mesa_batch_run(name):
    assert name in TINY, f"no tiny design for scenario {name!r}: add one to TINY"
    model_cls = load_scenario(name)
    params = TINY[name]
    n_points = 1
    for v in params.values():
        n_points *= len(v) if isinstance(v, list) else 1

    df = _batch(model_cls, params)
    assert df["RunId"].nunique() == n_points * len(SEEDS)
    assert sorted(df["rng"].unique()) == SEEDS
    reporters = list(model_cls(**_first_point(params), rng=0).datacollector.model_reporters)
    assert reporters and set(reporters) <= set(df.columns)
    assert df[reporters].notna().any().any()  # a reporter may be NaN at the end (no robot out)
    # the same explicit seeds give the same rows
    again = _batch(model_cls, params)
    pd.testing.assert_frame_equal(df, again)


def _first_point(params: dict) -> dict:
    return {k: v[0] if isinstance(v, list) else v for k, v in params.items()}
