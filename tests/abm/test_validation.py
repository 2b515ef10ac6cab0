"""The validation helper: messages name the parameter, the value and what is accepted."""

import numpy as np
import pytest

from abm.validation import check_bool, check_choice, check_int, check_matrix, check_number


def test_number_interval_message():
    with pytest.raises(ValueError, match=r"eta must be in \(0, 1\]; got 1.5"):
        check_number("eta", 1.5, low=0, high=1, low_inclusive=False)
    with pytest.raises(ValueError, match=r"eta must be in \(0, 1\]; got 0"):
        check_number("eta", 0, low=0, high=1, low_inclusive=False)
    assert check_number("eta", 1, low=0, high=1, low_inclusive=False) == 1.0


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), "0.1", None, True])
def test_number_rejects_non_finite_and_non_numbers(bad):
    with pytest.raises(ValueError, match="eta must be"):
        check_number("eta", bad, low=0)


def test_int():
    assert check_int("n_games", 3, low=1) == 3
    assert check_int("n_games", 3.0, low=1) == 3
    with pytest.raises(ValueError, match=r"n_games must be an integer in \[1, inf\]; got 0"):
        check_int("n_games", 0, low=1)
    with pytest.raises(ValueError, match="n_games must be an integer; got 2.5"):
        check_int("n_games", 2.5)


def test_choice_lists_the_options():
    with pytest.raises(ValueError, match="shot_model must be one of 'eq46', 'eq47'; got 'x'"):
        check_choice("shot_model", "x", ["eq46", "eq47"])


def test_bool():
    assert check_bool("carry", np.bool_(True)) is True
    with pytest.raises(ValueError, match="carry must be True or False"):
        check_bool("carry", 1)


def test_matrix_checks():
    assert check_matrix("payoff", [[1, 2], [3, 4]], square=True).shape == (2, 2)
    with pytest.raises(ValueError, match=r"payoff must be square; got shape \(2, 3\)"):
        check_matrix("payoff", np.zeros((2, 3)), square=True)
    with pytest.raises(ValueError, match="payoff must contain only finite numbers"):
        check_matrix("payoff", [[1, np.nan]])
    with pytest.raises(ValueError, match="payoff must be a 2-D matrix"):
        check_matrix("payoff", [1, 2])
    with pytest.raises(ValueError, match="payoff must be a 2-D matrix of numbers"):
        check_matrix("payoff", [["a", "b"]])
    with pytest.raises(ValueError, match=r"payoff must have shape \(2, 'any'\)"):
        check_matrix("payoff", np.zeros((3, 3)), shape=(2, None))


def test_matrix_and_vector_bounds_name_the_parameter():
    with pytest.raises(ValueError, match=r"payoff must have at most shape \(2, 'any'\); got"):
        check_matrix("payoff", np.zeros((3, 2)), max_rows=2)
    with pytest.raises(ValueError, match=r"payoff must have every \|entry\| <= 10; got 11"):
        check_matrix("payoff", [[1, -11]], max_abs=10)


# Extreme but finite values: each either runs to finite metrics or is refused with a
# ValueError that names the parameter (never overflow, NaN, "Singular matrix" or an LP
# RuntimeError).
ZS_GAME = [[1, -1], [-1, 1]]
EXTREMES = [
    ("zero-sum", {"n_iterations": 1e12}, "n_iterations must be an integer in"),
    ("zero-sum", {"collect_every": 10**9}, "collect_every must be an integer in"),
    ("zero-sum", {"payoff": [[1e300, -1e300], [-1e300, 1e300]]}, "payoff must have every"),
    ("zero-sum", {"payoff": np.zeros((1001, 2))}, "payoff must have at most shape"),
    ("zero-sum", {"payoff": [[1e100, -1e100], [-1e100, 1e100]]}, None),
    ("zero-sum", {"payoff": [[1e-300, -1e-300], [-1e-300, 1e-300]]}, None),
    ("zero-sum", {"payoff": ZS_GAME, "mapping_a": [[1, 0], [0, 1e-7]]}, "mapping_a is near-sing"),
    ("zero-sum", {"payoff": ZS_GAME, "mapping_a": np.eye(2) * 1e-300}, "mapping_a must have its"),
    ("zero-sum", {"payoff": ZS_GAME, "mapping_a": np.eye(2) * 1e100}, None),
    ("leaving-room", {"n_games": 1e12}, "n_games must be an integer in"),
    ("leaving-room", {"max_seconds": 10**12}, "max_seconds must be an integer in"),
    ("leaving-room", {"payoff_x": [1e308] * 3}, "payoff_x must have every"),
    ("leaving-room", {"payoff_x": [1e100] * 3, "payoff_y": [-1e100] * 3}, None),
    ("leaving-room", {"payoff_x": [1e-300] * 3, "payoff_y": [-1e-300] * 3}, None),
    ("leaving-room", {"initial_traits": [[1e308, 1e308]] * 3}, None),
    ("leaving-room", {"start_positions": [[1e300, 0], [0, 0], [0, 5]]}, "start_positions must"),
]


@pytest.mark.parametrize(("scenario", "params", "message"), EXTREMES)
def test_extreme_values_run_finite_or_are_refused_by_name(scenario, params, message):
    import warnings

    from abm.scenarios import load_scenario

    cls = load_scenario(scenario)
    short = {"zero-sum": {"n_iterations": 30}, "leaving-room": {"n_games": 3}}[scenario]
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # an overflow warning is a failure too
        if message is not None:
            with pytest.raises(ValueError, match=message):
                cls(**{**short, **params}, rng=1).run()
            return
        metrics = cls(**{**short, **params}, rng=1).run()
    numbers = [v for v in metrics.values() if isinstance(v, float)]
    assert numbers and all(np.isfinite(numbers)), metrics


def test_frozen_keys_tell_types_and_signed_zeros_apart():
    from abm.validation import frozen_key

    assert frozen_key((1, True, 1.0, "1", None)) == frozen_key((1, True, 1.0, "1", None))
    assert len({frozen_key(v) for v in (1, True, 1.0, -0.0, 0.0, "1", (1,), [1])}) == 8
    assert frozen_key([1, (2.0, [None])]) is not None
    assert frozen_key((1, np.float64(2.0))) is None and frozen_key({"a": 1}) is None


def test_checked_sets_keep_a_bounded_number_of_results_across_threads():
    import threading

    from abm.validation import CheckedSets

    kept = CheckedSets(maxsize=8)
    calls = []

    def check(k):
        calls.append(k)
        return ("checked", k)

    assert kept.get(None, lambda: check(-1)) == ("checked", -1)
    assert kept.get(None, lambda: check(-1)) == ("checked", -1) and len(kept) == 0
    assert calls == [-1, -1]  # no key: checked every time

    def build(offset):
        for k in range(200):
            assert kept.get(((k + offset) % 20,), lambda k=k: check((k + offset) % 20)) == (
                "checked",
                (k + offset) % 20,
            )

    threads = [threading.Thread(target=build, args=(t,)) for t in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(kept) == 8
    calls.clear()
    kept.get((5,), lambda: check(5))
    assert kept.get((5,), lambda: check(5)) == ("checked", 5) and calls in ([], [5])
