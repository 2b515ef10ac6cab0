"""Parameter validation at the boundary of every model and command.

One small set of helpers, in the manner of scikit-learn's ``_param_validation``: each
check names the parameter, the value received and what is accepted, and raises
:class:`~abm.errors.UsageError`, a ValueError (the command line turns it into one line and
exit code 2).
"""

from __future__ import annotations

import math
import numbers
import threading
from collections.abc import Callable, Iterable
from typing import Any

import numpy as np

from abm.core.errors import UsageError

#: Largest seed a sweep, a run or the command line takes: seeds are stored in Parquet
#: int64 columns and in ``sweep.json``, and read back as the same integer.
MAX_SEED = 2**63 - 1


def _fmt(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def check_number(
    name: str,
    value: Any,
    *,
    low: float | None = None,
    high: float | None = None,
    low_inclusive: bool = True,
    high_inclusive: bool = True,
) -> float:
    """Return ``value`` as a finite float inside the given interval, or raise.

    >>> check_number("eta", 0.1, low=0, high=1, low_inclusive=False)
    0.1
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise UsageError(f"{name} must be a real number; got {_fmt(value)}")
    value = float(value)
    if not math.isfinite(value):
        raise UsageError(f"{name} must be finite; got {_fmt(value)}")
    interval = _interval(low, high, low_inclusive, high_inclusive)
    if low is not None and (value < low or (value == low and not low_inclusive)):
        raise UsageError(f"{name} must be in {interval}; got {_fmt(value)}")
    if high is not None and (value > high or (value == high and not high_inclusive)):
        raise UsageError(f"{name} must be in {interval}; got {_fmt(value)}")
    return value


def check_int(name: str, value: Any, *, low: int | None = None, high: int | None = None) -> int:
    """Return ``value`` as an int inside ``[low, high]``, or raise."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        if isinstance(value, float) and value.is_integer():
            value = int(value)
        else:
            raise UsageError(f"{name} must be an integer; got {_fmt(value)}")
    value = int(value)
    interval = _interval(low, high, True, True, integer=True)
    if (low is not None and value < low) or (high is not None and value > high):
        raise UsageError(f"{name} must be an integer in {interval}; got {_fmt(value)}")
    return value


def check_seed(name: str, value: Any) -> int:
    """Return ``value`` as a seed in ``[0, MAX_SEED]``, or raise."""
    return check_int(name, value, low=0, high=MAX_SEED)


def check_choice(name: str, value: Any, options: Iterable[Any]) -> Any:
    """Return ``value`` if it is one of ``options``, or raise naming them all."""
    options = list(options)
    if value not in options:
        accepted = ", ".join(repr(o) for o in options)
        raise UsageError(f"{name} must be one of {accepted}; got {_fmt(value)}")
    return value


def check_bool(name: str, value: Any) -> bool:
    """Return ``value`` if it is a bool (or numpy bool), or raise."""
    if not isinstance(value, bool | np.bool_):
        raise UsageError(f"{name} must be True or False; got {_fmt(value)}")
    return bool(value)


#: What every model's ``rng`` accepts (Mesa hands it to ``numpy.random.default_rng``);
#: integers are those ``--seed`` takes and a sweep stores (a Parquet int64).
RNG_ACCEPTED = (
    "None, an integer in [0, 2**63 - 1], or a numpy Generator, BitGenerator or SeedSequence"
)


def check_rng(value: Any) -> Any:
    """Return ``rng`` as a model hands it to Mesa (numpy integers as Python ints), or raise."""
    if type(value) is int and 0 <= value < 2**63:  # the common case, without the ABC checks
        return value
    if value is None or isinstance(
        value, np.random.Generator | np.random.BitGenerator | np.random.SeedSequence
    ):
        return value
    if isinstance(value, numbers.Integral) and not isinstance(value, bool | np.bool_):
        if 0 <= int(value) < 2**63:
            return int(value)
    raise UsageError(f"rng must be {RNG_ACCEPTED}; got {_fmt(value)}")


def check_matrix(
    name: str,
    value: Any,
    *,
    shape: tuple[int | None, int | None] | None = None,
    square: bool = False,
    nonnegative: bool = False,
    min_rows: int = 1,
    min_cols: int = 1,
    max_rows: int | None = None,
    max_cols: int | None = None,
    max_abs: float | None = None,
) -> np.ndarray:
    """Return ``value`` as a finite 2-D float array, or raise.

    ``shape`` may hold ``None`` for a free dimension; ``max_rows`` / ``max_cols`` bound the
    size and ``max_abs`` every entry's magnitude (so sums and products cannot overflow).
    """
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise UsageError(f"{name} must be a 2-D matrix of numbers; got {_fmt(value)}") from None
    if arr.ndim != 2:
        raise UsageError(f"{name} must be a 2-D matrix; got an array with {arr.ndim} dimension(s)")
    if not np.all(np.isfinite(arr)):
        raise UsageError(f"{name} must contain only finite numbers (no NaN or inf)")
    rows, cols = arr.shape
    if rows < min_rows or cols < min_cols:
        raise UsageError(
            f"{name} must have at least {min_rows} row(s) and {min_cols} column(s); "
            f"got shape {arr.shape}"
        )
    if (max_rows is not None and rows > max_rows) or (max_cols is not None and cols > max_cols):
        shown = tuple("any" if m is None else m for m in (max_rows, max_cols))
        raise UsageError(f"{name} must have at most shape {shown}; got shape {arr.shape}")
    _check_magnitude(name, arr, max_abs)
    if square and rows != cols:
        raise UsageError(f"{name} must be square; got shape {arr.shape}")
    if shape is not None:
        want_r, want_c = shape
        if (want_r is not None and rows != want_r) or (want_c is not None and cols != want_c):
            shown = tuple("any" if s is None else s for s in shape)
            raise UsageError(f"{name} must have shape {shown}; got {arr.shape}")
    if nonnegative and np.any(arr < 0):
        raise UsageError(f"{name} must be non-negative")
    return arr


def check_vector(
    name: str,
    value: Any,
    *,
    length: int | None = None,
    nonnegative: bool = False,
    max_abs: float | None = None,
) -> np.ndarray:
    """Return ``value`` as a finite 1-D float array (every ``|entry| <= max_abs``), or raise."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise UsageError(f"{name} must be a vector of numbers; got {_fmt(value)}") from None
    if arr.ndim != 1:
        raise UsageError(f"{name} must be a 1-D vector; got an array with {arr.ndim} dimension(s)")
    if not np.all(np.isfinite(arr)):
        raise UsageError(f"{name} must contain only finite numbers (no NaN or inf)")
    if length is not None and arr.shape[0] != length:
        raise UsageError(f"{name} must have length {length}; got {arr.shape[0]}")
    _check_magnitude(name, arr, max_abs)
    if nonnegative and np.any(arr < 0):
        raise UsageError(f"{name} must be non-negative; got {_fmt(arr.tolist())}")
    return arr


def _check_magnitude(name: str, arr: np.ndarray, max_abs: float | None) -> None:
    if max_abs is not None and arr.size and float(np.max(np.abs(arr))) > max_abs:
        raise UsageError(
            f"{name} must have every |entry| <= {max_abs:g}; got {float(np.max(np.abs(arr))):g}"
        )


def _interval(low, high, low_inclusive, high_inclusive, integer=False) -> str:
    if integer:
        lo = "-inf" if low is None else str(low)
        hi = "inf" if high is None else str(high)
        return f"[{lo}, {hi}]"
    left = "[" if (low is not None and low_inclusive) else "("
    right = "]" if (high is not None and high_inclusive) else ")"
    lo = "-inf" if low is None else f"{low:g}"
    hi = "inf" if high is None else f"{high:g}"
    return f"{left}{lo}, {hi}{right}"


def frozen_key(value: Any) -> tuple | None:
    """A hashable key of ``value`` and its types, for None, bool, int, float (by its bits:
    -0.0 is not 0.0), str and tuples or lists of them; None for anything else."""
    kind = type(value)
    if kind is float:
        return (kind, value.hex())
    if value is None or kind is bool or kind is int or kind is str:
        return (kind, value)
    if kind is tuple or kind is list:
        parts = []
        for item in value:  # (the scalars inline: a parameter set is mostly scalars)
            sub = type(item)
            if sub is float:
                parts.append((sub, item.hex()))
            elif item is None or sub is bool or sub is int or sub is str:
                parts.append((sub, item))
            else:
                part = frozen_key(item)
                if part is None:
                    return None
                parts.append(part)
        return (kind, tuple(parts))
    return None


class CheckedSets:
    """The checked form of a model's parameter sets, by a :func:`frozen_key` of them.

    Sweeps and the report build thousands of models from a few parameter sets; a model
    checks a set once and later models with the same plain values (and types: ``True``
    is not ``1``) take the kept result, which they must copy where they change it. At most
    ``maxsize`` sets are kept (the oldest goes first); the writes hold a lock, so models
    built in several threads (a page's, a pool's) share one cache safely.
    """

    def __init__(self, maxsize: int = 256) -> None:
        self.maxsize = maxsize
        self._sets: dict[tuple, Any] = {}
        self._lock = threading.Lock()

    def __len__(self) -> int:
        return len(self._sets)

    def get(self, key: tuple | None, check: Callable[[], Any]) -> Any:
        """The kept result for ``key``, else ``check()`` (kept unless ``key`` is None)."""
        if key is None:
            return check()
        checked = self._sets.get(key)
        if checked is None:
            checked = check()
            with self._lock:
                if len(self._sets) >= self.maxsize:
                    del self._sets[next(iter(self._sets))]  # the oldest set
                self._sets[key] = checked
        return checked
