"""abm search --repeats: importances with their spread over independent searches, sentences
from the ranges, on a model whose dependences are planted (tests/abm/search_models.py)."""

from __future__ import annotations

from types import SimpleNamespace

import pandas as pd
import pytest

import abm.search as search
from abm.cli import main
from abm.explore import load_spec
from abm.search_repeats import importance_sentences, repeat_seed, run_repeats, spread

MODEL = "search_models:ChoiceModel"
FAST = dict(engine="serial", figures=False, min_missions=2, max_missions=2, patience=1000)


def _fake(values: dict[tuple[str, str], list[float]]) -> list[SimpleNamespace]:
    """Searches whose importances are given: (objective, parameter) -> one per search."""
    spec = load_spec(MODEL)
    k = len(next(iter(values.values())))
    frames = [
        pd.DataFrame(
            [{"objective": o, "parameter": p, "importance": v[i]} for (o, p), v in values.items()]
        )
        for i in range(k)
    ]
    return [SimpleNamespace(spec=spec, importances=f) for f in frames]


def test_a_choice_matters_only_when_its_range_clears_its_null():
    n2, n3 = search.null_name(2), search.null_name(3)
    imps = spread(_fake({
        ("T", "a"): [0.50, 0.60, 0.70],  # 3 options: above its null (max 0.20) and all others
        ("T", "b"): [0.12, 0.30, 0.15],  # 2 options: above its null (max 0.10), not a's range
        ("T", "c"): [0.15, 0.25, 0.10],  # 3 options: min 0.10 below its null's max 0.20
        ("T", "k"): [0.05, 0.00, 0.02],  # a loose number: against the largest null
        ("T", n2): [0.10, 0.05, 0.02],
        ("T", n3): [0.20, 0.05, 0.05],
    }))  # fmt: skip
    d = imps.set_index("parameter")
    assert d.loc["a", ["mean", "min", "max"]].tolist() == pytest.approx([0.6, 0.5, 0.7])
    assert d.at["a", "sd"] == pytest.approx(0.1)
    assert d.null.to_dict() == {"a": n3, "b": n2, "c": n3, "k": n3, n2: "", n3: ""}
    assert d.matters.to_dict() == {"a": True, "b": True, "c": False, "k": False, n2: False,
                                   n3: False}  # fmt: skip
    assert d.stands_out[d.stands_out].index.tolist() == ["a"]
    (line,) = importance_sentences(imps)
    assert line == (
        "T: a (0.50-0.70; its null 0.05-0.20) stands out over 3 searches (mean 0.60), above "
        "every other choice's range; also above their nulls: b (0.12-0.30; its null 0.02-0.10)."
    )
    none = spread(_fake({("T", "a"): [0.3, 0.1], ("T", n3): [0.2, 0.2]}))
    assert importance_sentences(none) == [
        "T: no choice's importance over 2 searches clears its null (the largest mean: a "
        "(0.10-0.30; its null 0.20-0.20)): the searches do not tell which choices matter."
    ]


def test_the_null_choices_leave_the_search_as_it_was(tmp_path):
    kw = dict(params=["k=0:1"], budget=10, seed=3, startup=4, importance_seeds=2, **FAST)
    plain = search.run_search(MODEL, tmp_path / "plain", **kw)
    nulls = search.run_search(MODEL, tmp_path / "null", null=True, **kw)
    pd.testing.assert_frame_equal(plain.table, nulls.table)  # same readings, same missions
    names = set(nulls.importances.parameter)
    assert {search.null_name(2), search.null_name(3)} <= names  # b has 2 options, a and c 3
    assert not any(search.is_null(p) for p in plain.importances.parameter)


def test_repeated_searches_find_the_planted_dependences(tmp_path):
    """Table A depends on a and b, Table B on c and k: over 3 searches of 24 trials, b stands
    out for Table A and c, k matter for Table B; no choice a table does not depend on is
    said to matter (seed 0; measured, docs/search.md)."""
    res = run_repeats(MODEL, tmp_path / "r", repeats=3, seed=0, params=["k=0:1"], budget=24,
                      importance_seeds=2, **FAST)  # fmt: skip
    assert res.seeds == [repeat_seed(0, k) for k in range(3)] and len(set(res.seeds)) == 3
    assert [len(r.table) for r in res.searches] == [24, 24, 24]
    d = res.importances.set_index(["objective", "parameter"])
    said = {o: set(d.loc[o].index[d.loc[o].matters]) for o in ("Table A", "Table B")}
    assert said == {"Table A": {"b"}, "Table B": {"c", "k"}}
    assert d.loc["Table A"].stands_out["b"]
    text = (tmp_path / "r" / search.REPORT).read_text()
    assert "- Table A: b (" in text and "stands out over 3 searches" in text
    assert (tmp_path / "r" / search.IMPORTANCES).exists()
    assert (tmp_path / "r" / "repeat-2" / search.SEARCH).exists()


def test_the_command_runs_repeats_and_refuses_a_shared_study(tmp_path, capsys):
    out = tmp_path / "s"
    argv = ["search", MODEL, "--out", str(out), "--engine", "serial", "--budget", "3",
            "--max-missions", "2", "--repeats", "2", "--seed", "1", "--no-progress"]  # fmt: skip
    assert main(argv) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith(f"- Search 0 (seed {repeat_seed(1, 0)}, repeat-0/): 3 trials")
    assert lines[-1].endswith(f"2 searches; importances in {out / 'importances.csv'}")
    assert (out / "repeats.json").exists() and (out / "repeat-1" / search.SEARCH).exists()
    code = main([*argv, "--storage", "sqlite:///x.db"])
    err = capsys.readouterr().err
    assert code == 2 and "--storage holds one study" in err


def test_a_tiny_range_above_its_null_is_printed_so_that_it_shows():
    """Ranges below 0.1 keep two significant digits: "above its null" must be visible in
    the numbers printed beside it (two decimals made both 0.00-0.00 on tracking's Table 7)."""
    n2 = search.null_name(2)
    imps = spread(_fake({("T", "b"): [0.0021, 0.0043, 0.003], ("T", n2): [0.00065, 0.0016, 0.001]}))
    (line,) = importance_sentences(imps)
    assert "b (0.0021-0.0043; its null 0.00065-0.0016)" in line
