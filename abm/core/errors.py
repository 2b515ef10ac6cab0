"""The two kinds of error the ``abm`` command tells apart (docs/errors.md).

:class:`UsageError` is what the user typed: one line, exit code 2. :class:`ModelError` is an
exception a model raised in its ``__init__`` or its ``step()``, carrying the model's name and
the step: one line naming both, exit code 1, the whole traceback with ``--traceback``.
"""

from __future__ import annotations

import os

#: The environment variable that, set (to anything but 0), shows tracebacks as ``--traceback``
#: does; the command sets it for its own run, so worker processes see it too.
TRACEBACK_VARIABLE = "ABM_TRACEBACK"


class UsageError(ValueError):
    """A problem with what the user typed: a command-line value, a parameter value checked
    at the boundary, a folder or a targets file that cannot be used, a refused command.

    The command reports it in one line with exit code 2. It is a ValueError, so code that
    catches ValueError around a check keeps working.
    """


class ModelError(Exception):
    """An exception a model raised while it was built (``step`` None) or stepped.

    ``model`` is the model class's name, ``step`` the model's ``steps`` counter when the
    exception escaped (Mesa counts a step before it runs it: the first step is step 1),
    and ``error`` the exception itself, also this one's ``__cause__``.
    """

    def __init__(self, model: str, step: int | None, error: BaseException) -> None:
        super().__init__(model, step, error)
        self.model, self.step, self.error = model, step, error

    def where(self) -> str:
        """``in __init__`` or ``at step N``."""
        return "in __init__" if self.step is None else f"at step {self.step}"

    def __str__(self) -> str:
        return f"{self.model} raised {type(self.error).__name__} {self.where()}: {self.error}"


def traceback_wanted() -> bool:
    """Whether the user asked for whole tracebacks (``--traceback`` or ``ABM_TRACEBACK=1``)."""
    return os.environ.get(TRACEBACK_VARIABLE, "") not in ("", "0")


def model_cause(exc: BaseException) -> BaseException:
    """The exception a model raised, when ``exc`` is a :class:`ModelError`; else ``exc``."""
    return exc.error if isinstance(exc, ModelError) else exc


def interrupt_within(exc: BaseException) -> KeyboardInterrupt | None:
    """The Ctrl+C hidden in ``exc``'s chain (``__cause__``, ``__context__``), or None.

    An extension module whose import Ctrl+C interrupts (pybind11's, such as matplotlib's
    ``ft2font``, imported lazily inside a model's ``__init__``) turns the KeyboardInterrupt
    into ``ImportError: initialization failed`` with the interrupt as its cause: that is
    the user's Ctrl+C, not the model's error."""
    seen: set[int] = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, KeyboardInterrupt):
            return exc
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return None


def refused(exc: BaseException) -> bool:
    """Whether building a model failed because it refuses its parameter values: a
    ValueError or TypeError, the model's own (in a :class:`ModelError`) or its checks'."""
    return isinstance(model_cause(exc), ValueError | TypeError)
