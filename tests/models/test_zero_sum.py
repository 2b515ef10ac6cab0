"""Scenario 1: personality-trait fictitious play (sec. 4.2, Algorithm 2, Tables 2-3)."""

import subprocess
import sys
from pathlib import Path

import nashpy
import numpy as np
import pandas as pd
import pytest
from zero_sum_reference import ReferenceGame

from abm.games import best_response_row
from abm.mesa_compat import collection_times, next_step_time
from models.zero_sum import ZeroSumGameModel
from models.zero_sum.model import PAPER_MAPPING_A, PAPER_MAPPING_B, PAPER_PAYOFF

TABLE3 = {  # the paper's experimental frequencies, percent
    "A1": 22.04, "A2": 23.93, "A3": 54.03,
    "B1": 1.05, "B2": 36.10, "B3": 0.02, "B4": 56.39, "B5": 0.0, "B6": 6.44,
}  # fmt: skip


def run_seeds(n_seeds, **params):
    rows = []
    for seed in range(n_seeds):
        model = ZeroSumGameModel(**params, collect_every=10**6, rng=seed)
        rows.append(model.run())
    return pd.DataFrame(rows)


@pytest.fixture(scope="module")
def classic_fp():
    """Table 3's setting: eta = 1 with beliefs first (classic fictitious play), 20 seeds."""
    return run_seeds(20, eta=1.0, update_order="beliefs-first", n_iterations=5000)


@pytest.fixture(scope="module")
def literal():
    """The paper's stated setting: eta = 0.1, traits before frequencies, 20 seeds."""
    return run_seeds(20, eta=0.1, update_order="paper", n_iterations=5000)


def test_defaults_are_the_papers_game():
    model = ZeroSumGameModel(rng=0)
    np.testing.assert_array_equal(model.payoff, PAPER_PAYOFF)
    np.testing.assert_array_equal(model.mapping_a, PAPER_MAPPING_A)
    np.testing.assert_array_equal(model.mapping_b, PAPER_MAPPING_B)
    assert model.player_a.traits.shape == (5,) and model.player_b.traits.shape == (10,)
    assert model.eta == 0.1 and model.update_order == "paper"
    assert np.all((model.player_a.traits >= 0) & (model.player_a.traits <= 1))


def test_strategy_recursion_identity():
    """A (A^T (A A^T)^-1) = I makes q(t+1) = (1 - eta) q(t) + eta beta exactly."""
    model = ZeroSumGameModel(eta=0.1, rng=5)
    for _ in range(200):
        before = {p: (p.raw_strategy.copy(), best_response_row(p.payoff, p.seen)) for p in
                  (model.player_a, model.player_b)}  # fmt: skip
        model.step()
        for p, (q, beta) in before.items():
            np.testing.assert_allclose(p.raw_strategy, 0.9 * q + 0.1 * beta, atol=1e-12)


def test_empirical_frequency_is_running_average_eq12():
    model = ZeroSumGameModel(rng=3, n_iterations=300)
    seen_b = []
    for _ in range(300):
        model.step()
        seen_b.append(model.player_b.last_action)
    counts = np.bincount(seen_b, minlength=6) / len(seen_b)
    np.testing.assert_allclose(model.player_a.belief, counts, atol=1e-12)
    np.testing.assert_allclose(model.player_b.empirical_frequency, counts, atol=1e-12)


def test_table3_classic_fictitious_play(classic_fp):
    df = classic_fp
    assert df.exploitability.between(0.045, 0.065).all(), df.exploitability.describe()
    for label, paper in TABLE3.items():
        ours = 100 * df[f"freq_{label}"].mean()
        tol = 3.0 if label in ("B4", "B6") else 2.0
        assert abs(ours - paper) <= tol, (label, ours, paper)
    assert abs(df.mean_payoff_b.mean() - 0.071) <= 0.01
    assert df.freq_B3.mean() < 0.001 and df.freq_B5.mean() < 0.001


def test_literal_reading_is_far_from_table3_at_5000(literal):
    """eta = 0.1 as Algorithm 2 states does not give Table 3 in 5000 iterations."""
    assert literal.exploitability.between(0.25, 0.36).all(), literal.exploitability.describe()


def test_literal_reading_keeps_converging():
    model = ZeroSumGameModel(eta=0.1, n_iterations=50_000, collect_every=5000, rng=0)
    model.run()
    v = model.datacollector.get_model_vars_dataframe().set_index("iteration").exploitability
    v = v.drop(0).to_numpy()
    assert np.all(np.diff(v[[0, 1, 3, 9]]) < 0), v  # 5k > 10k > 20k > 50k
    assert 0.05 < v[-1] < 0.12


def test_identity_mapping_with_eta1_is_fictitious_play_like_nashpy():
    """Identity mappings, eta = 1, beliefs first: play is exactly nashpy's fictitious play
    started from our first round (a generic game, so best responses never tie)."""
    gen = np.random.default_rng(11)
    m = gen.normal(size=(4, 5))
    model = ZeroSumGameModel(
        payoff=m, eta=1.0, update_order="beliefs-first", n_iterations=400, rng=2
    )
    assert np.array_equal(model.mapping_a, np.eye(4)) and np.array_equal(model.mapping_b, np.eye(5))
    model.step()
    counts = [model.player_a.action_counts.copy(), model.player_b.action_counts.copy()]
    theirs = nashpy.Game(m, -m).fictitious_play(iterations=399, play_counts=counts)
    next(theirs)  # the starting counts
    for ref in theirs:
        model.step()
        np.testing.assert_array_equal(model.player_a.action_counts, ref[0])
        np.testing.assert_array_equal(model.player_b.action_counts, ref[1])


def test_datacollector_columns_and_values():
    model = ZeroSumGameModel(rng=1, n_iterations=50)
    model.run()
    df = model.datacollector.get_model_vars_dataframe().iloc[1:]  # after iteration 0
    assert len(df) == 50
    for col in ["payoff_b", "mean_payoff_b", "exploitability", "q_A1", "q_B6", "freq_A3"]:
        assert col in df
    np.testing.assert_allclose(df.payoff_b.cumsum() / np.arange(1, 51), df.mean_payoff_b)
    q = df[[f"q_B{i}" for i in range(1, 7)]].to_numpy()
    np.testing.assert_allclose(q.sum(axis=1), 1.0)
    assert (df.exploitability >= 0).all()


def test_same_seed_same_data_and_different_seed_differs():
    def frame(seed):
        model = ZeroSumGameModel(rng=seed, n_iterations=300)
        model.run()
        return model.datacollector.get_model_vars_dataframe()

    pd.testing.assert_frame_equal(frame(7), frame(7))
    assert not frame(7).equals(frame(8))


def test_same_seed_same_data_in_a_fresh_process():
    code = (
        "from models.zero_sum import ZeroSumGameModel as Z;"
        "m = Z(rng=7, n_iterations=300); m.run();"
        "print(m.datacollector.get_model_vars_dataframe().to_json())"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    model = ZeroSumGameModel(rng=7, n_iterations=300)
    model.run()
    assert out.stdout.strip() == model.datacollector.get_model_vars_dataframe().to_json()


@pytest.mark.parametrize(
    ("params", "message"),
    [
        ({"eta": 0.0}, r"eta must be in \(0, 1\]"),
        ({"eta": 1.5}, r"eta must be in \(0, 1\]"),
        ({"eta": float("nan")}, "eta must be finite"),
        ({"payoff": [[1, np.nan], [0, 1]]}, "payoff must contain only finite numbers"),
        ({"payoff": [1, 2, 3]}, "payoff must be a 2-D matrix"),
        ({"mapping_a": np.ones((3, 5))}, "mapping_a must have full row rank 3"),
        ({"mapping_b": np.eye(6)[:, :4]}, "mapping_b must have at least as many traits"),
        ({"mapping_a": np.eye(4)}, "mapping_a must have one row per strategy"),
        ({"n_traits_a": 7}, "mapping_a must be given as a matrix when n_traits_a"),
        ({"mapping_a": np.eye(3), "n_traits_a": 5}, "n_traits_a must equal the number of col"),
        ({"update_order": "random"}, "update_order must be one of 'paper', 'beliefs-first'"),
        ({"n_iterations": 0}, "n_iterations must be an integer"),
        ({"payoff": [[1, -1], [-1, 1]], "mapping_a": "paper"}, "only defined for the paper"),
        ({"mapping_a": "pseudo"}, "mapping_a must be one of 'paper', 'identity'"),
    ],
)
def test_bad_parameters_are_named(params, message):
    with pytest.raises(ValueError, match=message):
        ZeroSumGameModel(**params)


def test_other_games_and_mappings_run():
    model = ZeroSumGameModel(
        payoff=[[0, -1, 1], [1, 0, -1], [-1, 1, 0]], eta=1.0, update_order="beliefs-first",
        n_iterations=3000, rng=0,
    )  # fmt: skip
    out = model.run()
    assert out["game_value_b"] == pytest.approx(0.0, abs=1e-9)
    # fictitious play converges in empirical frequencies for zero-sum games (Robinson 1951)
    assert out["exploitability"] < 0.05
    wide = ZeroSumGameModel(
        payoff=[[1, -1], [-1, 1]], mapping_a=[[1, 0, 0.5], [0, 1, 0.5]], n_iterations=10, rng=0
    )
    assert wide.player_a.traits.shape == (3,)
    wide.run()


# -- issue 11: the framework law changes no number; step 0 and agent reporters --------------
DATA = Path(__file__).parent / "data"


def test_round1_frames_agree_until_round1_broke_an_exact_tie_by_rounding():
    """Frames recorded with the round-1 code, seed 7: the same to rounding for iterations
    1-3. After iteration 3, B's best response is an exact tie of actions 0 and 2 (exact
    rational arithmetic below); round 1 summed the float belief through BLAS and its
    rounding picked 2, while the model now sums the opponent's counts (exact) and takes the
    lowest index, 0, as eq. (10)-(11)'s tie rule says (docs/paper-notes.md)."""
    from fractions import Fraction

    model = ZeroSumGameModel(n_iterations=100, rng=7)
    model.run()
    old = pd.read_csv(DATA / "zero_sum_seed7_100.csv", index_col=0)
    new = model.datacollector.get_model_vars_dataframe()
    new = new.iloc[1:].reset_index(drop=True)[old.columns]  # round 1 skipped iteration 0
    pd.testing.assert_frame_equal(new.iloc[:3], old.iloc[:3], rtol=1e-12, check_dtype=False)
    assert not np.allclose(new.iloc[3], old.iloc[3], rtol=1e-12, equal_nan=True)

    replay = ZeroSumGameModel(n_iterations=100, rng=7)
    for _ in range(3):
        replay.step()
    b, counts = replay.player_b, replay.player_a.action_counts
    exact = [sum(map(lambda v, c: Fraction(v) * Fraction(c), row, counts)) for row in b.payoff]
    assert [i for i, v in enumerate(exact) if v == max(exact)] == [0, 2]
    assert np.argmax(b.best_response()) == 0


def test_same_seed_gives_the_same_frames_to_the_last_bit_on_any_cpu():
    """Seed 7, 100 iterations, pinned bit for bit (tests/models/data/zero_sum_seed7_100_fixed.csv,
    written by this code). No BLAS call is on the path, so the frames do not depend on the
    CPU nor on OpenBLAS's or numba's kernel choice; .ci/run reruns this test under other
    OPENBLAS_CORETYPE values and NUMBA_CPU_NAME=generic."""
    model = ZeroSumGameModel(n_iterations=100, rng=7)
    model.run()
    pinned = pd.read_csv(DATA / "zero_sum_seed7_100_fixed.csv", index_col=0)
    new = model.datacollector.get_model_vars_dataframe()
    pd.testing.assert_frame_equal(new, pinned, check_exact=True, check_dtype=False)


def test_step_zero_and_agent_reporters():
    model = ZeroSumGameModel(n_iterations=3, rng=1)
    start = model.datacollector.get_model_vars_dataframe().iloc[0]
    assert start.iteration == 0 and np.isnan(start.payoff_b)
    assert start.q_A1 == pytest.approx(model.player_a.strategy[0])
    model.run()
    agents = model.datacollector.get_agent_vars_dataframe()
    assert len(agents) == 4 * 2
    last = agents.xs(3, level="Step")
    a, b = last.iloc[0], last.iloc[1]
    assert a.player == "A" and b.player == "B"
    assert a.g5 == model.player_a.g5 and np.isnan(a.g6)  # A has 5 traits, B 10
    assert b.g10 == model.player_b.traits[9]
    assert a.reward == -b.reward == model.payoff[int(a.action), int(b.action)]


# -- issue 10: the compiled kernel is the plain per-agent model, bit for bit ----------------
COMPILED_CASES = {
    "paper": {},
    "classic-fp": {"eta": 1.0, "update_order": "beliefs-first"},
    "identity": {"mapping_a": "identity", "mapping_b": "identity", "eta": 0.3},
    "other-game": {
        "payoff": np.random.default_rng(4).normal(size=(4, 5)),
        "mapping_a": np.random.default_rng(5).random((4, 7)),
        "update_order": "beliefs-first",
        "collect_every": 7,
    },
}


@pytest.mark.parametrize("case", list(COMPILED_CASES))
def test_compiled_steps_are_the_plain_reference_in_lock_step(case):
    """step() through the kernel: every action, trait, strategy, belief and count equals
    the per-agent numpy model's after every iteration (exactly, not approximately).

    The kernel's matrix products are numba's np.dot, which calls scipy's OpenBLAS where
    numpy calls its own; on this machine the two give identical results for every shape
    and layout here. A machine where they differ fails this test, it does not pass by luck.
    """
    model = ZeroSumGameModel(**COMPILED_CASES[case], n_iterations=300, rng=3)
    ref = ReferenceGame.like(model, 3)
    for _ in range(300):
        model.step()
        ref.step()
        for mine, theirs in ((model.player_a, ref.player_a), (model.player_b, ref.player_b)):
            assert mine.last_action == theirs.last_action
            assert mine.last_reward == theirs.last_reward
            for name in ("traits", "raw_strategy", "strategy", "belief", "action_counts"):
                np.testing.assert_array_equal(getattr(mine, name), getattr(theirs, name))
            np.testing.assert_array_equal(mine.empirical_frequency, theirs.empirical_frequency)
    assert model.steps == ref.steps == 300 and model.time == 300.0 and not model.running


@pytest.mark.parametrize("case", list(COMPILED_CASES))
def test_compiled_run_gives_the_plain_references_frames_exactly(case):
    """run() in one kernel call: model and agent frames equal Mesa's DataCollector over the
    per-agent model, same columns, dtypes, index and values (check_exact)."""
    model = ZeroSumGameModel(**COMPILED_CASES[case], n_iterations=400, rng=11)
    ref = ReferenceGame.like(model, 11)
    out = model.run()
    ref.run()
    ours, theirs = model.datacollector, ref.datacollector
    pd.testing.assert_frame_equal(
        ours.get_model_vars_dataframe(), theirs.get_model_vars_dataframe(), check_exact=True
    )
    pd.testing.assert_frame_equal(
        ours.get_agent_vars_dataframe(), theirs.get_agent_vars_dataframe(), check_exact=True
    )
    assert ours.model_vars.keys() == theirs.model_vars.keys()
    for name, values in theirs.model_vars.items():  # NaN-aware, element types included
        mine = ours.model_vars[name]
        assert [type(v) for v in mine] == [type(v) for v in values], name  # int iteration
        np.testing.assert_array_equal(mine, values)
    assert collection_times(ours) == collection_times(theirs)
    assert out["exploitability"] == ours.get_model_vars_dataframe().exploitability.iloc[-1]
    assert out["mean_payoff_b"] == ref.total_payoff_b / 400


def test_run_step_and_run_again_keep_mesas_clock_and_the_same_trajectory():
    """A partial run, single steps and the rest: the same data as one run, and Mesa's
    steps, time and next step event move as if step() had been called each time."""
    whole = ZeroSumGameModel(n_iterations=120, collect_every=5, rng=9)
    whole.run()
    parts = ZeroSumGameModel(n_iterations=120, collect_every=5, rng=9)
    parts.run(max_steps=37)
    assert parts.steps == 37 and parts.time == 37.0 and parts.running
    assert next_step_time(parts) == 38.0
    for _ in range(4):
        parts.step()
    assert parts.steps == 41 and parts.time == 41.0
    parts.run()
    assert parts.steps == 120 and not parts.running
    pd.testing.assert_frame_equal(
        parts.datacollector.get_model_vars_dataframe(),
        whole.datacollector.get_model_vars_dataframe(),
        check_exact=True,
    )


class _Marker:
    def __init__(self):
        self.seen_at = []

    def mark(self):
        self.seen_at.append(self.model.steps)


def test_a_scheduled_event_still_fires_at_its_time_during_run():
    """With an event of its own on the model, run() steps one iteration at a time, so the
    event sees the model at its time; the data are those of the uninterrupted run."""
    plain = ZeroSumGameModel(n_iterations=60, rng=2)
    plain.run()
    model = ZeroSumGameModel(n_iterations=60, rng=2)
    marker = _Marker()
    marker.model = model
    model.schedule_event(marker.mark, at=25.5)
    model.run()
    assert marker.seen_at == [25] and model.steps == 60
    pd.testing.assert_frame_equal(
        model.datacollector.get_model_vars_dataframe(),
        plain.datacollector.get_model_vars_dataframe(),
        check_exact=True,
    )


def test_players_are_views_of_the_game_arrays_and_writing_traits_renews_the_strategy():
    from abm.choice import as_distribution
    from abm.fixedmath import matvec

    model = ZeroSumGameModel(rng=4)
    a = model.player_a
    assert list(model.agents) == [model.player_a, model.player_b]
    assert np.shares_memory(a.traits, model.game.a.traits)
    assert np.shares_memory(model.player_b.belief, model.game.b.belief)
    a.traits = np.full(5, 0.2)
    np.testing.assert_array_equal(a.raw_strategy, matvec(PAPER_MAPPING_A, np.full(5, 0.2)))
    np.testing.assert_array_equal(a.strategy, as_distribution(a.raw_strategy))
    assert a.last_action is None and a.last_reward is None
    model.step()
    assert a.last_reward == model.payoff[a.last_action, model.player_b.last_action]


def test_runs_drawn_in_blocks_give_the_same_data(monkeypatch):
    """run() draws its uniforms DRAW_BLOCK iterations at a time; any block size gives the
    run of single draws (rng.random((k, 2)) is 2k calls of rng.random())."""
    import models.zero_sum.model as zs

    whole = ZeroSumGameModel(n_iterations=200, collect_every=3, rng=6)
    whole.run()
    monkeypatch.setattr(zs, "DRAW_BLOCK", 17)
    blocks = ZeroSumGameModel(n_iterations=200, collect_every=3, rng=6)
    blocks.run()
    pd.testing.assert_frame_equal(
        blocks.datacollector.get_model_vars_dataframe(),
        whole.datacollector.get_model_vars_dataframe(),
        check_exact=True,
    )
    assert blocks.rng.random() == whole.rng.random()  # the generators end in one state


def test_compiled_products_are_the_python_sides_bit_for_bit_and_the_best_response_its_argmax():
    """The kernel's M y, x^T M and x . y are abm.games' fixed-order products (no BLAS) to
    the last bit, for rows shorter and longer than numpy's 8-wide pairwise blocks; its best
    response is numpy's argmax of them on exact ties, one-ulp gaps and generic beliefs."""
    from abm.fixedmath import fixed_dot, matvec, vecmat
    from models.zero_sum import kernel as K

    gen = np.random.default_rng(8)
    rps = np.array([[0.0, -1.0, 1.0], [1.0, 0.0, -1.0], [-1.0, 1.0, 0.0]])
    cases = [(rps, np.full(3, 1 / 3)), (rps, np.zeros(3)), (-PAPER_PAYOFF.T, np.full(3, 1 / 3))]
    for _ in range(300):
        m = gen.normal(size=(int(gen.integers(2, 8)), int(gen.integers(2, 40))))
        y = gen.dirichlet(np.ones(m.shape[1]))
        cases.append((m, y))
        tie = m.copy()
        tie[1] = np.nextafter(tie[0], np.inf) if gen.random() < 0.5 else tie[0]
        cases.append((tie, y))  # row 1 equal to row 0, or one ulp above it entry-wise
        cases.append((np.asfortranarray(-m.T), gen.dirichlet(np.ones(m.shape[0]))))
    for payoff, y in cases:
        m, n = payoff.shape
        values, work = np.empty(m), np.empty(max(m, n))
        assert K.best_response(payoff, y, values, work) == int(np.argmax(matvec(payoff, y)))
        np.testing.assert_array_equal(values, matvec(payoff, y))
        x = gen.dirichlet(np.ones(m))
        xm = np.array([K.col_dot(x, payoff, j, work) for j in range(n)])
        np.testing.assert_array_equal(xm, vecmat(x, payoff))
        assert K.vec_dot(y, y, work) == fixed_dot(y, y)


@pytest.mark.parametrize("case", ["paper", "classic-fp"])
def test_free_running_games_end_exactly_as_the_plain_reference(case):
    """Six seeds of 1500 iterations each, run free: the same end-of-run metrics, exactly."""
    for seed in range(6):
        params = {**COMPILED_CASES[case], "n_iterations": 1500, "collect_every": 10**6}
        model = ZeroSumGameModel(**params, rng=seed)
        out = model.run()
        ref = ReferenceGame.like(model, seed)
        ref.run()
        np.testing.assert_array_equal(model.player_a.action_counts, ref.player_a.action_counts)
        np.testing.assert_array_equal(model.player_b.traits, ref.player_b.traits)
        assert out["mean_payoff_b"] == ref.total_payoff_b / 1500
        last = ref.datacollector.get_model_vars_dataframe().iloc[-1]
        assert out["exploitability"] == last.exploitability
        assert out["exploitability_q"] == last.exploitability_q
