"""Scenario 4, foraging: determinism, the law's invariants, the choice rule, the hazard."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from abm.choice import boltzmann_probabilities
from abm.cli import main as abm_main
from models.foraging import ForagingModel


def _frames(**params):
    m = ForagingModel(n_steps=40, **params)
    m.run()
    dc = m.datacollector
    return dc.get_model_vars_dataframe(), dc.get_agent_vars_dataframe()


def test_same_seed_same_data_different_seed_different():
    a, b, c = _frames(rng=4), _frames(rng=4), _frames(rng=5)
    pd.testing.assert_frame_equal(a[0], b[0])
    pd.testing.assert_frame_equal(a[1], b[1])
    assert not a[0].equals(c[0])


def test_same_seed_same_data_in_a_fresh_process():
    code = (
        "from models.foraging import ForagingModel; m = ForagingModel(n_steps=30, rng=9); "
        "print(m.run()['food_per_robot_step'])"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert float(out.stdout) == ForagingModel(n_steps=30, rng=9).run()["food_per_robot_step"]


def test_without_hazard_boldness_never_falls_and_takes_over():
    """Caution is rewarded only by hits. With risk 0, eq. (5) with F = [eaten, 0] and eq. (4)
    give c' = c / (1 + eta e) each step, so c_T = c_0 / prod_t (1 + eta e_t) exactly."""
    m = ForagingModel(risk=0.0, n_steps=150, rng=2)
    before = m.traits.copy()
    previous = before.copy()
    for _ in range(150):
        m.step()
        assert np.all(m.traits[:, 0] >= previous[:, 0] - 1e-15)  # up to round-off
        previous = m.traits.copy()
    assert m.total_hits == 0
    eaten = m.datacollector.get_agent_vars_dataframe().eaten.unstack("AgentID").iloc[1:]
    expected = before[:, 1] / np.prod(1 + m.law.eta * eaten.to_numpy(), axis=0)
    np.testing.assert_allclose(m.traits[:, 1], expected, rtol=1e-12)
    assert m.traits[:, 0].min() > before[:, 0].max()


def test_riskier_world_makes_a_more_cautious_swarm():
    caution = {
        risk: np.mean([ForagingModel(risk=risk, rng=s).run()["mean_caution"] for s in range(3)])
        for risk in (0.1, 0.4, 0.8)
    }
    assert caution[0.1] < caution[0.4] < caution[0.8], caution


def test_fixed_traits_never_move():
    for params, atol in (({"learn": False}, 0.0), ({"eta": 0.0}, 1e-15)):
        m = ForagingModel(n_steps=20, rng=3, **params)
        start = m.traits.copy()
        m.run()
        # eta = 0 still renormalises (eq. 4) every step: round-off only
        np.testing.assert_allclose(m.traits, start, rtol=0, atol=atol)


def test_hits_only_on_hazard_cells_at_the_given_rate():
    model, agents = _frames(risk=0.3, n_robots=60, hazard_size=10, learn=False, rng=1)
    steps = agents.xs(slice(1, None), level="Step", drop_level=False)
    safe = steps[steps.risk == 0]
    risky = steps[steps.risk > 0]
    assert not safe.hit.any()
    n, rate = len(risky), risky.hit.mean()
    assert n > 500 and abs(rate - 0.3) < 4 * np.sqrt(0.3 * 0.7 / n), (n, rate)
    assert (model.hits.iloc[1:].to_numpy() == steps.groupby("Step").hit.sum().to_numpy()).all()


def test_food_is_conserved_and_bounded():
    m = ForagingModel(n_steps=60, regrowth=0.1, rng=6)
    cap = m.capacity
    for _ in range(60):
        before = m.grid.food.data.sum()
        m.step()
        food = m.grid.food.data
        eaten = m.rewards[:, 0]
        assert np.all(food >= 0) and np.all(food <= cap)
        assert np.all((eaten >= 0) & (eaten <= m.bite))
        regrown = food.sum() - (before - eaten.sum())
        assert -1e-9 <= regrown <= 0.1 * cap.sum() + 1e-9


def test_cell_choice_is_the_boltzmann_rule_of_eq28():
    m = ForagingModel(n_robots=1, temperature=0.5, rng=0)
    robot = m.robots.to_list()[0]
    robot.traits = [0.7, 0.3]
    cells = [robot.cell, *robot.cell.neighborhood]
    u = robot.utilities(cells)
    food = np.array([c.food for c in cells])
    risk = np.array([c.risk for c in cells])
    np.testing.assert_allclose(u, 0.7 * food - 0.3 * risk)
    np.testing.assert_allclose(
        m.choice.probabilities(u), boltzmann_probabilities(u, temperature=0.5)
    )


def test_standard_reporters_and_step_zero():
    model, agents = _frames(rng=8)
    assert list(model.columns[:4]) == [
        "mean_boldness",
        "std_boldness",
        "mean_caution",
        "std_caution",
    ]
    assert len(model) == 41 and model.food_eaten.iloc[0] == 0
    np.testing.assert_allclose(model.mean_boldness + model.mean_caution, 1.0)
    last = agents.xs(40, level="Step")
    assert model.mean_boldness.iloc[-1] == pytest.approx(last.boldness.mean())


@pytest.mark.parametrize(
    ("params", "message"),
    [
        ({"risk": 1.5}, r"risk must be in \[0, 1\]; got 1.5"),
        ({"n_robots": 0}, "n_robots must be"),
        ({"temperature": 0}, r"temperature must be in \(0, inf\); got 0"),
        ({"hazard_size": 30}, "hazard_size must be"),
        ({"n_steps": 10**12}, r"n_steps must be an integer in \[1, 100000\]; got 1000000000000"),
        ({"n_robots": 10**6}, r"n_robots must be an integer in \[1, 10000\]; got 1000000"),
        ({"width": 10**5}, r"width must be an integer in \[3, 500\]; got 100000"),
        ({"height": 501}, r"height must be an integer in \[3, 500\]; got 501"),
    ],
)
def test_parameters_are_validated(params, message):
    with pytest.raises(ValueError, match=message):
        ForagingModel(**params)


def test_the_page_sliders_of_every_size_are_bounded():
    from abm.viz import parameter_inputs
    from models.foraging.model import MAX_ROBOTS, MAX_SIDE, MAX_STEPS

    inputs = parameter_inputs(ForagingModel)
    top = {"width": MAX_SIDE, "height": MAX_SIDE, "n_robots": MAX_ROBOTS, "n_steps": MAX_STEPS}
    for name, most in top.items():
        assert 1 <= inputs[name]["max"] <= most, (name, inputs[name])
        ForagingModel(**{"n_steps": 1, name: inputs[name]["max"]})  # the slider's end is valid


def test_command_line_runs_the_scenario(capsys, tmp_path):
    out = tmp_path / "run.csv"
    argv = ["run", "foraging", "--seed", "3", "--param", "n_steps=20", "--out", str(out)]
    assert abm_main(argv) == 0
    assert "food_per_robot_step" in capsys.readouterr().out
    assert len(pd.read_csv(out)) == 21  # step 0 and 20 steps
    assert {"boldness", "caution"} <= set(pd.read_csv(tmp_path / "run_agents.csv").columns)
