"""Repeated searches (``abm search --repeats K``): K independent searches of one space, and
each choice's fANOVA importance per objective with its spread over them.

Search ``k`` runs :func:`abm.studies.search.run_search` into ``OUT/repeat-<k>/`` with the seed
``SeedSequence(seed, spawn_key=(0x4E9EA7, k))`` (its trials' samplers and missions both
follow from it), the settings otherwise the same, and the null choices
(:func:`abm.studies.search.null_name`: one per number of options the space's choices have, seen by
no model, suggested last, so the readings tried are those of the search without them).
Per objective and choice the importances of the K
searches (each the mean over its evaluator seeds) give a mean, sd, min and max;
``OUT/importances.csv`` holds them, ``OUT/search.md`` the sentences, ``OUT/search.png``
the figure. A sentence names a choice only from those ranges: it *matters* for a table
when its smallest importance over the K searches is above the largest of the null with as
many options (fANOVA counts a categorical's one-hot columns: more options, more chance
splits), and *stands out* when it is above every other choice's largest as well.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from abm.core.atomic import write_atomic
from abm.core.validation import MAX_SEED, check_int, check_seed
from abm.studies.search import FIGURE, IMPORTANCES, REPORT, SearchResult, is_null, run_search

#: the repeated search's own settings (its root seed, for a resume)
REPEATS_JSON = "repeats.json"
#: spawn key of the repeats' seeds
_REPEAT_KEY = 0x4E9EA7
COLUMNS = ["objective", "parameter", "mean", "sd", "min", "max", "repeats", "null", "matters",
           "stands_out"]  # fmt: skip


def repeat_seed(seed: int, k: int) -> int:
    """The seed of search ``k`` of a repeated search with root seed ``seed``."""
    ss = np.random.SeedSequence(seed, spawn_key=(_REPEAT_KEY, k))
    return int(ss.generate_state(1, np.uint64)[0]) % (MAX_SEED + 1)


@dataclass
class RepeatsResult:
    """The K searches and the importances' spread over them (``importances``: one row per
    objective and parameter, :data:`COLUMNS` then ``repeat_<k>``)."""

    out: Path
    searches: list[SearchResult]
    seeds: list[int]
    importances: pd.DataFrame

    @property
    def objectives(self) -> list[str]:
        return self.searches[0].objectives

    @property
    def summary(self) -> Any:
        """The sweep summary a command reports: the first search's with failed runs, else
        the last search's."""
        bad = [r.summary for r in self.searches if not r.summary.ok]
        return (bad or [self.searches[-1].summary])[0]


def distinct_readings(res: SearchResult) -> set[tuple[Any, ...]]:
    """The readings a search's trials tried (each once, whatever its parameters)."""
    cols = list(res.spec.choices)
    t = res.table
    cols = [c for c in cols if c in t]
    return set(t[cols].astype(str).itertuples(index=False, name=None)) if len(t) else set()


def run_repeats(
    scenario: str | type,
    out: str | Path,
    *,
    repeats: int = 3,
    seed: int = 0,
    figures: bool = True,
    **search: Any,
) -> RepeatsResult:
    """``repeats`` independent searches of ``scenario`` into ``out/repeat-<k>/`` (each as
    :func:`abm.studies.search.run_search` with ``search``'s settings, its seed from ``seed`` and
    ``k``: :func:`repeat_seed`, the null choice added) and the importances' spread over
    them (see the module's docstring). Resumable as each search is."""
    repeats = check_int("repeats", repeats, low=2, high=1000)
    seed = check_seed("seed", seed)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    meta = json.dumps({"seed": seed, "repeats": repeats}, indent=1)
    write_atomic(out / REPEATS_JSON, lambda tmp: Path(tmp).write_text(meta))
    seeds = [repeat_seed(seed, k) for k in range(repeats)]
    searches = [
        run_search(scenario, out / f"repeat-{k}", seed=s, null=True, figures=figures, **search)
        for k, s in enumerate(seeds)
    ]
    imps = spread(searches)
    res = RepeatsResult(out, searches, seeds, imps)
    write_atomic(out / IMPORTANCES, lambda tmp: imps.to_csv(tmp, index=False))
    text = "\n".join(repeats_lines(res, seed)) + "\n"
    write_atomic(out / REPORT, lambda tmp: Path(tmp).write_text(text))
    if figures:
        fig = spread_figure(imps)
        write_atomic(out / FIGURE, lambda tmp: fig.savefig(tmp, format="png", dpi=110))
        import matplotlib.pyplot as plt

        plt.close(fig)
    return res


def null_of(spec: Any, param: str, nulls: Sequence[str]) -> str | None:
    """The null choice a parameter's importance is compared with: the one with as many
    options as the choice (a loose number, or a choice with more options than any null:
    the null with the most)."""
    if not nulls:
        return None
    sizes = {int(n.split()[-1].rstrip(")")): n for n in nulls}
    opts = spec.choices.get(param)
    k = max(2, len(opts)) if opts is not None else None
    return sizes.get(k, sizes[max(sizes)]) if k is not None else sizes[max(sizes)]


def spread(searches: list[SearchResult]) -> pd.DataFrame:
    """Per objective and parameter the importance over the searches: mean, sd (ddof 1),
    min, max; ``null`` the null choice it is compared with (:func:`null_of`); ``matters``
    (its min above that null's max) and ``stands_out`` (its min above every other
    parameter's max too); then each search's value (``repeat_<k>``, 0 where a search's
    fANOVA did not list the parameter)."""
    per = []
    for k, res in enumerate(searches):
        if len(res.importances):
            d = res.importances.set_index(["objective", "parameter"]).importance
            per.append(d.rename(f"repeat_{k}"))
    if not per:
        return pd.DataFrame(columns=COLUMNS)
    wide = pd.concat(per, axis=1).fillna(0.0)
    vals = wide.to_numpy()
    df = pd.DataFrame({"mean": vals.mean(axis=1), "sd": vals.std(axis=1, ddof=1) if
                       vals.shape[1] > 1 else 0.0, "min": vals.min(axis=1),
                       "max": vals.max(axis=1), "repeats": vals.shape[1]},
                      index=wide.index)  # fmt: skip
    df["null"], df["matters"], df["stands_out"] = "", False, False
    spec = searches[0].spec
    for obj in df.index.get_level_values(0).unique():
        d = df.loc[obj]
        nulls = [p for p in d.index if is_null(p)]
        real = [p for p in d.index if not is_null(p)]
        for param in real:
            ref = null_of(spec, param, nulls)
            lo = float(d.at[param, "min"])
            above = ref is None or lo > float(d.at[ref, "max"])
            others = d.loc[[p for p in real if p != param], "max"]
            df.loc[(obj, param), "null"] = ref or ""
            df.loc[(obj, param), "matters"] = bool(above)
            df.loc[(obj, param), "stands_out"] = bool(above and (lo > others).all())
    df = df.astype({"matters": bool, "stands_out": bool})
    df = pd.concat([df, wide], axis=1).reset_index()
    return df.sort_values(["objective", "mean"], ascending=[True, False], ignore_index=True)


def _range(r: Any) -> str:
    """An importance's range, each end to two decimals, or to two significant digits below
    0.1 (so that a range "above its null" shows it: 0.0021-0.0043 against 0.00065-0.0016,
    not 0.00-0.00 against 0.00-0.00)."""
    return f"{_number(r['min'])}-{_number(r['max'])}"


def _number(v: float) -> str:
    return f"{v:.2f}" if v == 0 or abs(v) >= 0.1 else f"{v:.2g}"


def importance_sentences(imps: pd.DataFrame) -> list[str]:
    """One sentence per objective, written from the ranges alone (see the module)."""
    lines = []
    for obj, d in imps.groupby("objective", sort=False):
        k = int(d.repeats.iloc[0])
        nulls = d[d.parameter.map(is_null)].set_index("parameter")
        real = d[~d.parameter.map(is_null)]

        def shown(r: Any, nulls: pd.DataFrame = nulls) -> str:
            ref = f"; its null {_range(nulls.loc[r.null])}" if r.null in nulls.index else ""
            return f"{r.parameter} ({_range(r)}{ref})"

        top = real[real.stands_out]
        above = ", ".join(shown(r) for _, r in real[real.matters & ~real.stands_out].iterrows())
        if len(top):
            r = top.iloc[0]
            s = (f"{obj}: {shown(r)} stands out over {k} searches (mean {r['mean']:.2f}), above "
                 "every other choice's range") + (
                f"; also above their nulls: {above}" if above else "")  # fmt: skip
        elif above:
            s = f"{obj}: above their nulls over {k} searches: {above}; none stands out"
        elif len(real):
            s = (f"{obj}: no choice's importance over {k} searches clears its null (the "
                 f"largest mean: {shown(real.iloc[0])}): the searches do not tell which "
                 "choices matter")  # fmt: skip
        else:
            s = f"{obj}: no importances (too few complete trials)"
        lines.append(s + ".")
    return lines


def repeats_lines(res: RepeatsResult, seed: int) -> list[str]:
    """search.md of a repeated search: the searches, then the importances' sentences."""
    first = res.searches[0]
    name = first.spec.scenario
    name = name if isinstance(name, str) else f"{name.__module__}:{name.__qualname__}"
    tried = set().union(*(distinct_readings(r) for r in res.searches))
    lines = [f"# {len(res.searches)} searches of {name} (root seed {seed})", ""]
    for k, (r, s) in enumerate(zip(res.searches, res.seeds, strict=True)):
        lines.append(
            f"- Search {k} (seed {s}, repeat-{k}/): {len(r.table)} trials, "
            f"{len(distinct_readings(r))} distinct readings, stopped by {r.stopped}, front "
            f"of {len(r.front)}."
        )
    lines.append(f"- {len(tried)} distinct readings over the {len(res.searches)} searches.")
    lines.append(
        "- Importances (fANOVA per search, mean over its evaluator seeds; here their range "
        "over the searches): a choice matters for a table when its smallest is above the "
        "largest of its null (the null choice with as many options), stands out when above "
        "every other choice's largest too."
    )
    lines += [f"- {s}" for s in importance_sentences(res.importances)]
    if res.importances.empty:
        lines.append("- No importances: too few complete trials (fANOVA needs 4 in a search).")
    return lines


def spread_figure(imps: pd.DataFrame, top: int = 10) -> Any:
    """Per objective the ``top`` choices by mean importance, a bar at the mean and a
    whisker over the searches' range; the null choices in grey."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    objs = list(dict.fromkeys(imps.objective)) or ["(none)"]
    fig, axes = plt.subplots(1, len(objs), figsize=(5 * len(objs), 4), squeeze=False)
    for ax, obj in zip(axes[0], objs, strict=True):
        d = imps[imps.objective == obj]
        if d.empty:
            ax.set_title("no importances (too few complete trials)")
            continue
        null = d.parameter.map(is_null).astype(bool)
        d = pd.concat([d[~null].head(top), d[null]])[::-1]
        y = np.arange(len(d))
        colors = ["0.6" if is_null(p) else "C0" for p in d.parameter]
        ax.barh(y, d["mean"], color=colors,
                xerr=[d["mean"] - d["min"], d["max"] - d["mean"]])  # fmt: skip
        ax.set_yticks(y, d.parameter)
        ax.set_xlabel("fANOVA importance (bar: mean, whisker: min-max over searches)")
        ax.set_title(obj)
    fig.tight_layout()
    return fig
