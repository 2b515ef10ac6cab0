"""Tables as Parquet bytes and back, without losing a value to its type.

A Parquet column has one type. A column whose values disagree (a metric that is a string
in some runs and a number in others, a bool beside an int), an integer outside int64 (or
outside float64's exact range beside floats), or a value Arrow cannot convert (a string
with lone surrogates) is stored as JSON text, one value a cell, and named in the file's
metadata (``json_columns``). Reading decodes it back to an object column holding each
value as it was (int, float, bool, str or None; NaN stays NaN). Every other column is
stored natively, exactly as before: whether a run survives never depends on the values
of the other runs of its chunk.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np
import pandas as pd

META_KEY = b"abm.sweep"
JSON_COLUMNS = "json_columns"
#: Integers a float64 column holds exactly.
_EXACT_FLOAT_INT = 2**53


def runs_frame(rows: Sequence[dict[str, Any]]) -> tuple[pd.DataFrame, set[str]]:
    """The runs rows as a DataFrame, and the columns that must be stored as JSON (their
    cells hold the rows' values, None where a row has none)."""
    df = pd.DataFrame(rows)
    as_json = set()
    for name in df.columns:
        values = [r.get(name) for r in rows]
        if needs_json(values):
            df[name] = pd.Series(values, dtype=object, index=df.index)
            as_json.add(str(name))
    return df, as_json


def needs_json(values: Iterable[Any]) -> bool:
    """Whether Python scalars (None: no value) cannot share one Parquet column exactly."""
    kinds, ints, missing = set(), [], False
    for v in values:
        if v is None:
            missing = True
            continue
        kind = _kind(v)
        kinds.add(kind)
        if kind == "int":
            ints.append(v)
    if not kinds or kinds in ({"bool"}, {"str"}):
        return False
    if not kinds <= {"int", "float"}:
        return True
    if "float" in kinds or missing:  # pandas makes the column float64
        return any(abs(v) > _EXACT_FLOAT_INT for v in ints)
    return not (-(2**63) <= min(ints) and max(ints) < 2**63) and not (
        min(ints) >= 0 and max(ints) < 2**64
    )


def _kind(v: Any) -> str:
    if isinstance(v, bool | np.bool_):
        return "bool"
    if isinstance(v, int | np.integer):
        return "int"
    if isinstance(v, float | np.floating):
        return "float"
    return "str" if isinstance(v, str) else "other"


def encode_table(df: pd.DataFrame, meta: dict[str, Any], as_json: Iterable[str] = ()) -> bytes:
    """``df`` as the bytes of a Parquet file whose metadata holds ``meta``; the columns
    ``as_json``, and any other column Arrow cannot convert, stored as JSON text."""
    import pyarrow as pa

    as_json = set(as_json)
    try:
        table = pa.Table.from_pandas(_jsoned(df, as_json), preserve_index=False)
    except (pa.ArrowException, OverflowError, UnicodeError, TypeError, ValueError):
        as_json |= {str(c) for c in df.columns if not _converts(df[c])}
        table = pa.Table.from_pandas(_jsoned(df, as_json), preserve_index=False)
    if as_json:
        meta = meta | {JSON_COLUMNS: sorted(as_json)}
    return encode_arrow(table, meta)


def encode_arrow(table: Any, meta: dict[str, Any]) -> bytes:
    """A pyarrow table as the bytes of a Parquet file whose metadata holds ``meta``."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    schema_meta = dict(table.schema.metadata or {})
    schema_meta[META_KEY] = json.dumps(meta, sort_keys=True).encode()
    sink = pa.BufferOutputStream()
    pq.write_table(table.replace_schema_metadata(schema_meta), sink)
    return sink.getvalue().to_pybytes()


def _converts(column: pd.Series) -> bool:
    import pyarrow as pa

    try:
        pa.array(column, from_pandas=True)
    except (pa.ArrowException, OverflowError, UnicodeError, TypeError, ValueError):
        return False
    return True


def _jsoned(df: pd.DataFrame, as_json: set[str]) -> pd.DataFrame:
    if not as_json:
        return df
    df = df.copy()
    for name in df.columns:
        if str(name) in as_json:
            df[name] = pd.Series([to_json(v) for v in df[name]], dtype=object, index=df.index)
    return df


def to_json(v: Any) -> str | None:
    """A cell of a JSON column (None: no value)."""
    if v is None:
        return None
    return json.dumps(v.item() if isinstance(v, np.generic) else v, default=repr)


def _from_json(text: str | None) -> Any:
    return None if text is None else json.loads(text)


def table_meta(table: Any) -> dict[str, Any]:
    """The ``abm.sweep`` metadata of a table read from a chunk file."""
    return json.loads(table.schema.metadata[META_KEY])


def table_rows(table: Any, meta: dict[str, Any]) -> list[dict[str, Any]]:
    """A chunk table as Python rows, JSON columns decoded (what the checks compare)."""
    rows = table.to_pylist()
    for name in meta.get(JSON_COLUMNS, ()):
        for row in rows:
            row[name] = _from_json(row.get(name))
    return rows


def table_frame(table: Any, meta: dict[str, Any]) -> pd.DataFrame:
    """A chunk table as a DataFrame, JSON columns decoded to object columns."""
    df = table.to_pandas()
    for name in meta.get(JSON_COLUMNS, ()):
        values = [_from_json(v) for v in table.column(name).to_pylist()]
        df[name] = pd.Series(values, dtype=object, index=df.index)
    return df
