"""Pickling and deep-copying a model on a Mesa grid with property layers (Mesa 3.5.1).

Mesa makes each grid's cells instances of a class of its own ("GridCell", one property per
layer: ``cell.food``) and registers ``mesa.discrete_space.grid.pickle_gridcell`` for it
with :mod:`copyreg`; that function's loader makes a new class for every cell. A loaded
grid gives its layers' properties to the first cell's class only, so every other cell
raises ``AttributeError: 'GridCell' object has no attribute 'food'``, and the loaded grid
cannot be pickled again (its cells' classes are registered nowhere).
:func:`picklable_grid` registers instead, for the grid's cell class, a reducer under which
the cells of one grid load as instances of one new class (registered in turn), to which
Mesa's ``Grid.__setstate__`` then gives the layers' properties.

This is the one module of ours that touches these Mesa privates: the registration of
``Grid.cell_klass`` with copyreg, the ``(dict, slots)`` state of ``Cell.__getstate__`` and
the class attribute ``_mesa_properties``; tests/abm/test_pickle.py pins the behaviour.
"""

from __future__ import annotations

import copyreg
import weakref
from typing import Any

from mesa.discrete_space.grid import Grid

__all__ = ["picklable_grid"]


def picklable_grid(grid: Grid) -> Grid:
    """Make ``grid`` (and so a model holding it) pickle and deep-copy with its property
    layers; returns it. Call it once the grid is made (before or after adding layers)."""
    if not isinstance(grid, Grid):
        raise ValueError(f"grid must be a mesa.discrete_space Grid; got {type(grid).__name__}")
    _register(grid.cell_klass)
    return grid


class _CellClass:
    """Stands for a grid's cell class in a pickle: one object for all the cells of one
    class, so that pickle's (and deepcopy's) memo loads the class once per grid."""

    def __init__(self, klass: type) -> None:
        self._klass = weakref.ref(klass)

    def __reduce__(self) -> tuple[Any, ...]:
        klass = self._klass()
        if klass is None:  # pragma: no cover - a cell keeps its class alive
            raise TypeError("the grid's cell class is gone")
        return _new_cell_class, (klass.__bases__[0], sorted(klass._mesa_properties))


def _register(klass: type) -> None:
    if "_pickle_as" not in klass.__dict__:
        klass._pickle_as = _CellClass(klass)
    copyreg.pickle(klass, _reduce_cell)


def _reduce_cell(cell: Any) -> tuple[Any, ...]:
    # (make the object from its class, then set its state): the cell is in the memo before
    # its agents, which point back at it, are loaded
    return _new_cell, (type(cell)._pickle_as,), cell.__getstate__()


def _new_cell_class(base: type, properties: list[str]) -> type:
    """The loaded grid's one cell class (as Mesa's Grid makes it), registered as its
    original was; Mesa's ``Grid.__setstate__`` adds the layers' properties to it."""
    klass = type("GridCell", (base,), {"_mesa_properties": set(properties), "__slots__": ()})
    _register(klass)
    return klass


def _new_cell(klass: type) -> Any:
    """An empty cell of ``klass``; pickle then sets its slots from the saved state."""
    return klass.__new__(klass)
