"""A scenario's open choices declared once, as the fields of a frozen dataclass, and what is
derived from them: validation, the kernel's named record, the explore space, the docs table.

Each field is an :func:`option`: its default, what it means, its accepted values (choices,
True/False, or a number range), the paper's place it reads, how a compiled kernel sees it
(a record field and the code of each value) and the values an explore space tries. A
dataclass built on :class:`Options` checks every field where it is made; :func:`schema_of`
gives the :class:`Schema` the rest is made from. Adding an option is then one declaration
(and its branch in the kernel and in the plain reference, where it changes the step).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any, ClassVar

import numpy as np

from abm.errors import UsageError
from abm.validation import check_bool, check_choice, check_number

#: The key of an option's declaration in its dataclass field's metadata.
OPTION = "abm.option"


@dataclasses.dataclass(frozen=True)
class Option:
    """One open choice: its accepted values, meaning, paper reference and kernel encoding."""

    name: str
    default: Any
    doc: str
    #: The accepted values of a choice (None: a bool, or a number in [low, high]).
    choices: tuple[Any, ...] | None = None
    low: float | None = None
    high: float | None = None
    low_inclusive: bool = True
    #: None is accepted besides the numbers (e.g. "no clipping").
    none: bool = False
    #: Where the paper states (or leaves open) the choice: "eq. (35)", "Algorithm 4, step 8".
    paper: str = ""
    #: How a kernel reads it: None (not a record field of its own), "value" (the value
    #: itself: float64, or bool for a True/False option), a mapping value -> code, or a
    #: function value -> code; a code is a bool, int or float, or a tuple of them for
    #: several fields.
    kernel: Mapping[Any, Any] | Callable[[Any], Any] | str | None = None
    #: The record field(s) the codes go to (default: the option's name).
    field: str | tuple[str, ...] | None = None
    #: What a function ``kernel`` computes (or, with no ``kernel``, what the model derives
    #: from the option), for the docs table.
    kernel_doc: str = ""
    #: The values an explore space tries, the default first (empty: not explored).
    explore: tuple[Any, ...] = ()
    #: False: ``explore`` keeps the order its space was made with, the default among them
    #: but not first (only an option in the space from its start: its reading numbers keep
    #: their meaning; an option that joins a space later starts at its default).
    explore_default_first: bool = True

    def check(self, value: Any, prefix: str = "") -> Any:
        """``value`` if accepted, else UsageError naming the option and its accepted values."""
        label = f"{prefix}.{self.name}" if prefix else self.name
        if self.choices is not None:
            return check_choice(label, value, self.choices)
        if isinstance(self.default, bool):
            return check_bool(label, value)
        if value is None and self.none:
            return None
        return check_number(
            label, value, low=self.low, high=self.high, low_inclusive=self.low_inclusive
        )

    @property
    def accepted(self) -> str:
        """The accepted values, as the docs table and the messages state them."""
        if self.choices is not None:
            return ", ".join(f"`{c!r}`" for c in self.choices)
        if isinstance(self.default, bool):
            return "`True`, `False`"
        # as check_number's message writes the interval
        lo = "(-inf" if self.low is None else f"{'[' if self.low_inclusive else '('}{self.low:g}"
        text = f"{lo}, {'inf)' if self.high is None else f'{self.high:g}]'}"
        return text + (", or `None`" if self.none else "")

    @property
    def fields(self) -> tuple[str, ...]:
        """The record fields this option's codes fill (none when the kernel does not read it)."""
        if self.kernel is None:
            return ()
        if self.field is None:
            return (self.name,)
        return (self.field,) if isinstance(self.field, str) else tuple(self.field)

    def code(self, value: Any) -> tuple[Any, ...]:
        """The kernel's code(s) for ``value``, one per record field."""
        if self.kernel == "value":
            out: Any = value
        elif isinstance(self.kernel, Mapping):
            out = self.kernel[value]
        elif callable(self.kernel):
            out = self.kernel(value)
        else:
            return ()
        return tuple(out) if isinstance(out, tuple) else (out,)

    def encoding(self) -> str:
        """How the kernel reads it, for the docs table."""
        if not self.fields:
            return self.kernel_doc or "(read by the model)"
        names = ", ".join(f"`{f}`" for f in self.fields)
        if self.kernel == "value":
            return f"{names} = value"
        if isinstance(self.kernel, Mapping):
            pairs = "; ".join(f"`{k!r}` -> {_code_text(v)}" for k, v in self.kernel.items())
            return f"{names}: {pairs}" + (f" {self.kernel_doc}" if self.kernel_doc else "")
        return f"{names} = {self.kernel_doc or 'f(value)'}"


def _code_text(code: Any) -> str:
    return "(" + ", ".join(map(repr, code)) + ")" if isinstance(code, tuple) else repr(code)


def option(default: Any, doc: str, **declared: Any) -> Any:
    """A dataclass field declared as an :class:`Option` (its name is the field's)."""
    return dataclasses.field(
        default=default, metadata={OPTION: {"default": default, "doc": doc, **declared}}
    )


def either(
    default: Any,
    other: Any,
    doc: str,
    *,
    field: str | None = None,
    default_code: bool = False,
    **declared: Any,
) -> Any:
    """A two-way choice, both values explored (the default first), read by a kernel (with a
    ``field``) as one bool: ``default`` -> ``default_code``, ``other`` -> its negation."""
    kernel = {default: default_code, other: not default_code} if field else None
    return option(default, doc, choices=(default, other), kernel=kernel, field=field,
                  explore=(default, other), **declared)  # fmt: skip


def flag(default: bool, doc: str, *, field: str, **declared: Any) -> Any:
    """A True/False option, both explored (the default first), read by a kernel as itself."""
    return option(default, doc, kernel="value", field=field, explore=(default, not default),
                  **declared)  # fmt: skip


class Options:
    """Base of a frozen dataclass of :func:`option` fields: each is checked where the
    object is made, the message naming ``{PREFIX}.{field}`` and its accepted values."""

    PREFIX: ClassVar[str] = "reading"

    def __post_init__(self) -> None:
        schema = schema_of(type(self))
        for opt in schema.options:
            opt.check(getattr(self, opt.name), schema.prefix)


class ModelOptions(Options):
    """Options a model takes as its keyword parameters (the leaving room's, the zero-sum
    game's): the messages name them bare, as the parameters they are."""

    PREFIX: ClassVar[str] = ""


def _dtype_of(codes: Sequence[Any]) -> str:
    if all(isinstance(c, bool | np.bool_) for c in codes):
        return "?"
    if all(isinstance(c, int | np.integer) and not isinstance(c, bool) for c in codes):
        return "i8"
    return "f8"


class Schema:
    """What is derived from a dataclass's options: checks, the kernel's record, the explore
    space and the docs table."""

    def __init__(self, cls: type, explore_order: Sequence[str] = ()) -> None:
        self.cls = cls
        self.prefix: str = getattr(cls, "PREFIX", "")
        opts = []
        for f in dataclasses.fields(cls):
            if OPTION not in f.metadata:
                raise TypeError(f"{cls.__name__}.{f.name} is not declared with abm.options.option")
            opts.append(Option(name=f.name, **f.metadata[OPTION]))
        self.options: tuple[Option, ...] = tuple(opts)
        self.by_name = {o.name: o for o in self.options}
        for o in self.options:
            o.check(o.default, self.prefix)  # a declaration's own default is accepted
            for v in o.explore:
                o.check(v, self.prefix)
            if o.explore and o.explore_default_first and not _same(o.explore[0], o.default):
                raise TypeError(f"{o.name}: its explore values must start with its default")
            if o.explore and not any(_same(v, o.default) for v in o.explore):
                raise TypeError(f"{o.name}: its explore values must include its default")
        explored = [o.name for o in self.options if o.explore]
        if sorted(explore_order) != sorted(explored):
            raise TypeError(
                f"{cls.__name__}.EXPLORE_ORDER must list the explored options once each: "
                f"{sorted(explored)}; got {list(explore_order)}"
            )
        self.explore_order = tuple(explore_order)
        #: (option, record fields, value -> codes) of each option the kernel reads.
        self._plan = [(o.name, o.fields, _coder(o)) for o in self.options if o.fields]

    def record_fields(self) -> list[tuple[str, str]]:
        """(field, dtype) of each record field the options fill, in declaration order: bool
        codes as numpy bools, int codes as int64, the rest (and "value" numbers) float64."""
        out: list[tuple[str, str]] = []
        for o in self.options:
            if not o.fields:
                continue
            if o.kernel == "value":
                kinds = ["?" if isinstance(o.default, bool) else "f8"] * len(o.fields)
            else:
                samples = [
                    o.code(v) for v in (o.kernel if isinstance(o.kernel, Mapping) else [o.default])
                ]
                kinds = [_dtype_of([c[k] for c in samples]) for k in range(len(o.fields))]
            out += zip(o.fields, kinds, strict=True)
        return out

    def record_dtype(self, extra: Sequence[tuple[str, str]] = ()) -> np.dtype:
        """The kernel's named record: the options' fields, then ``extra`` (what the model adds:
        the target, the trait law's rate, ...), aligned as numba reads it."""
        return np.dtype([*self.record_fields(), *extra], align=True)

    def codes(self, values: Any) -> dict[str, Any]:
        """Record field -> code of each option of ``values`` (an object with the options as
        attributes: the dataclass, or a model that keeps them)."""
        out: dict[str, Any] = {}
        for name, fields, code in self._plan:
            out.update(zip(fields, code(getattr(values, name)), strict=True))
        return out

    def record(self, values: Any, dtype: np.dtype, extra: Mapping[str, Any]) -> np.ndarray:
        """A one-element array of ``dtype`` (a :meth:`record_dtype`) holding the options'
        codes of ``values`` and the ``extra`` fields (the rest 0), written in one go."""
        fields = {**self.codes(values), **extra}
        out = np.zeros(1, dtype)
        out[0] = tuple(fields.get(name, 0) for name in dtype.names)
        return out

    def explore_choices(self) -> dict[str, list[Any]]:
        """The explore space's choices, index-stable: the option explored last comes first,
        at its default first, so an explore space's reading numbers keep their meaning when
        an option is appended to ``EXPLORE_ORDER`` (readings 0..old size - 1 are the old
        space, in its order: :meth:`abm.studies.explore.ExploreSpec.reading` varies the last choice
        fastest)."""
        return {name: list(self.by_name[name].explore) for name in reversed(self.explore_order)}

    def markdown(self) -> str:
        """The options as a markdown table (the generated docs page's body)."""
        head = "| option | default | accepted | paper | kernel | explored | meaning |"
        lines = [head, "|---|---|---|---|---|---|---|"]
        for o in self.options:
            explored = ", ".join(f"`{v!r}`" for v in o.explore) or "-"
            if o.explore and not o.explore_default_first:
                explored += " (the space's order since it was made)"
            cells = (f"`{o.name}`", f"`{o.default!r}`", o.accepted, o.paper or "-",
                     o.encoding(), explored, " ".join(o.doc.split()))  # fmt: skip
            lines.append("| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |")
        return "\n".join(lines) + "\n"


def _coder(o: Option) -> Callable[[Any], tuple[Any, ...]]:
    """``o.code`` made once: a table lookup for a mapping (the codes as tuples), else the
    value or the function's result as a tuple."""
    if o.kernel == "value":
        return lambda value: (value,)
    if isinstance(o.kernel, Mapping):
        table = {k: (c if isinstance(c, tuple) else (c,)) for k, c in o.kernel.items()}
        return table.__getitem__
    return o.code


def _same(a: Any, b: Any) -> bool:
    return (
        a is b
        or (type(a) is type(b) and a == b)
        or (isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b))
    )


@functools.cache
def schema_of(cls: type) -> Schema:
    """The :class:`Schema` of a dataclass of options (made once per class); its
    ``EXPLORE_ORDER`` class attribute lists the explored options in the order they joined
    the explore space (append only)."""
    if not dataclasses.is_dataclass(cls):
        raise UsageError(f"schema_of takes a dataclass of options; got {cls!r:.80}")
    return Schema(cls, getattr(cls, "EXPLORE_ORDER", ()))


def options_page(cls: type, title: str) -> str:
    """The generated docs page of a dataclass of options: a title, where it comes from and
    how to make it again, and :meth:`Schema.markdown`'s table."""
    ref = f"{cls.__module__}:{cls.__qualname__}"
    return (
        f"# {title}\n\n"
        f"Generated from the declarations of `{ref}` (abm.options); do not edit. Make it "
        f'again with `python -m abm.options {ref} "{title}" > <this file>` (a test checks '
        "it is up to date).\n\n"
        "*kernel*: the field(s) of the kernel's named record the option fills and the code of "
        "each value; *explored*: the values `abm explore` tries, the default first (unless "
        "said otherwise).\n\n" + schema_of(cls).markdown()
    )


if __name__ == "__main__":  # python -m abm.options package.module:Class "Title"
    import pkgutil
    import sys

    print(options_page(pkgutil.resolve_name(sys.argv[1]), sys.argv[2]), end="")
