"""The compiled foraging model gives the plain model's run: same seed, same frames."""

from __future__ import annotations

import subprocess
import sys

import mesa
import numpy as np
import pandas as pd
import pytest

from models.foraging import ForagingModel
from models.foraging.fast import FastForagingModel, forage_step


class PythonStepModel(FastForagingModel):
    """The arrays version: the same step function, run by Python instead of numba."""

    kernel = staticmethod(forage_step.py_func)


def _run(cls, **params):
    model = cls(**params)
    summary = model.run()
    dc = model.datacollector
    return model, summary, dc.get_model_vars_dataframe(), dc.get_agent_vars_dataframe()


@pytest.mark.parametrize(
    "params",
    [
        {"rng": 4, "n_steps": 40},
        {"rng": 5, "n_steps": 30, "risk": 0.8, "temperature": 0.2, "hit_penalty": 5.0},
        {"rng": 6, "n_steps": 25, "width": 7, "height": 12, "n_robots": 60, "hazard_size": 5},
        {"rng": 7, "n_steps": 20, "learn": False, "regrowth": 0.0, "bite": 0.3},
        {"rng": 8, "n_steps": 20, "eta": 0.0, "hazard_size": 0, "rich_food": 9.0},
        {
            "rng": 9,
            "n_steps": 15,
            "width": 3,
            "height": 3,
            "n_robots": 9,
            "hazard_size": 1,
            "eta": 0.5,
        },
    ],
)
def test_same_run_as_the_plain_model(params):
    plain = _run(ForagingModel, **params)
    fast = _run(FastForagingModel, **params)
    assert fast[1] == plain[1]  # metrics, exactly
    pd.testing.assert_frame_equal(fast[2], plain[2])  # model frame, every step
    pd.testing.assert_frame_equal(fast[3], plain[3])  # agent frame, every robot and step
    np.testing.assert_array_equal(fast[0].grid.food.data, plain[0].grid.food.data)
    cells = [(r.cell.coordinate, r.boldness) for r in fast[0].robots]
    assert cells == [(r.cell.coordinate, r.boldness) for r in plain[0].robots]


def test_the_grid_built_mid_run_takes_over_the_food_and_keeps_the_run():
    """Mesa's grid is built on first use (the page, a user), with the food as it is; from
    then on the kernel eats from its layer, and the run stays the plain model's."""
    plain, fast = ForagingModel(n_steps=30, rng=12), FastForagingModel(n_steps=30, rng=12)
    for _ in range(10):
        plain.step()
        fast.step()
    assert fast._grid is None
    np.testing.assert_array_equal(fast.grid.food.data, plain.grid.food.data)
    plain.run()
    fast.run()
    np.testing.assert_array_equal(fast.grid.food.data, plain.grid.food.data)
    assert fast.world.food.base is fast.grid.food.data  # the kernel works on the layer
    assert fast.grid.risk.data.sum() == plain.grid.risk.data.sum() > 0
    assert [r.cell.coordinate for r in fast.robots] == [r.cell.coordinate for r in plain.robots]
    pd.testing.assert_frame_equal(
        fast.datacollector.get_agent_vars_dataframe(),
        plain.datacollector.get_agent_vars_dataframe(),
    )


def test_the_step_in_python_is_the_same_run():
    params = {"rng": 3, "n_steps": 12, "risk": 0.5}
    python = _run(PythonStepModel, **params)
    pd.testing.assert_frame_equal(python[3], _run(FastForagingModel, **params)[3])


def test_neighbour_table_is_mesas_neighbourhood():
    for width, height in ((3, 3), (5, 8), (20, 20)):
        model = FastForagingModel(width=width, height=height, n_robots=2, hazard_size=0, rng=0)
        cells = model.cells
        index = {c.coordinate: k for k, c in enumerate(cells)}
        mesa_order = [[index[n.coordinate] for n in (c, *c.neighborhood)] for c in cells]
        np.testing.assert_array_equal(model.world.neighbours, mesa_order)
        food = model.grid.food.data
        food[1, 2] = 0.125  # the flat view is the layer's data
        assert model.world.food[index[(1, 2)]] == 0.125


def test_robots_are_views_of_the_swarm_arrays():
    model = FastForagingModel(n_steps=5, rng=2)
    model.run()
    robot = model.robots.to_list()[3]
    assert robot.eaten == model.swarm.eaten[3] and robot.hit == bool(model.swarm.hit[3])
    assert robot.cell is model.cells[model.swarm.cell[3]]
    robot.boldness = 0.9  # a write through the agent lands in the model's array
    np.testing.assert_allclose(model.traits[3], robot.traits)


def test_batch_run_and_a_fresh_process_see_the_same_run():
    rows = mesa.batch_run(
        FastForagingModel, {"n_steps": 10}, rng=[11], max_steps=10,
        number_processes=1, data_collection_period=-1, display_progress=False,
    )  # fmt: skip
    plain = ForagingModel(n_steps=10, rng=11)
    plain.run()
    assert rows[0]["mean_boldness"] == plain.datacollector.model_vars["mean_boldness"][-1]
    code = (
        "from models.foraging.fast import FastForagingModel; "
        "print(FastForagingModel(n_steps=30, rng=9).run()['food_per_robot_step'])"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert float(out.stdout) == ForagingModel(n_steps=30, rng=9).run()["food_per_robot_step"]


def test_command_line_runs_it_by_module_and_class(tmp_path, capsys):
    from abm.cli import main as abm_main

    outs = {}
    for name in ("foraging", "models.foraging.fast:FastForagingModel"):
        out = tmp_path / f"{name.split(':')[-1]}.csv"
        argv = ["run", name, "--seed", "3", "--param", "n_steps=15", "--out", str(out)]
        assert abm_main(argv) == 0
        outs[name] = (pd.read_csv(out), pd.read_csv(out.with_name(out.stem + "_agents.csv")))
    assert "food_per_robot_step" in capsys.readouterr().out
    plain, fast = outs.values()
    pd.testing.assert_frame_equal(fast[0], plain[0])
    pd.testing.assert_frame_equal(fast[1], plain[1])
