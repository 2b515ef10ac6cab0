"""Draws from a model's numpy Generator inside compiled code, without passing the Generator.

numba can take a ``numpy.random.Generator`` as an argument, but typing and unboxing one costs
several microseconds a call, more than a small kernel's step. numpy documents a lower-level
door to every BitGenerator: its ``bitgen_t`` struct (numpy's random C API: the state pointer,
then the ``next_uint64``, ``next_uint32`` and ``next_double`` functions), in the PyCapsule
``bit_generator.capsule``, and the same two addresses in ``bit_generator.ctypes``. A kernel
given the addresses of ``next_double`` (what ``Generator.random`` calls once per value) and
its state as integers draws the very same numbers, and moves the Generator's state just as
``rng.random`` would, for about a nanosecond a value.
"""

from __future__ import annotations

import ctypes

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

_capsule_pointer = ctypes.pythonapi.PyCapsule_GetPointer
_capsule_pointer.restype = ctypes.c_void_p
_capsule_pointer.argtypes = [ctypes.py_object, ctypes.c_char_p]
#: The first fields of numpy's bitgen_t: state, next_uint64, next_uint32, next_double.
_BITGEN_HEAD = ctypes.c_void_p * 4


def next_double_address(rng: np.random.Generator) -> tuple[int, int]:
    """(address of ``next_double``, address of its state) of ``rng``'s BitGenerator, valid
    while ``rng`` lives: read from its ``bitgen_t`` (``bit_generator.capsule``, a few
    microseconds; ``bit_generator.ctypes`` gives the same two, but builds its ctypes
    interface on first use, ~15 us a Generator)."""
    bitgen = _capsule_pointer(rng.bit_generator.capsule, b"BitGenerator")
    state, _, _, next_double = _BITGEN_HEAD.from_address(bitgen)
    return next_double, state


@intrinsic
def _next_double(typingctx, fn, state):
    """Call ``double fn(void *state)`` at the address ``fn``."""
    sig = types.float64(types.intp, types.intp)

    def codegen(context, builder, signature, args):
        void_p = ir.IntType(8).as_pointer()
        fnty = ir.FunctionType(ir.DoubleType(), [void_p])
        call = builder.inttoptr(args[0], fnty.as_pointer())
        return builder.call(call, [builder.inttoptr(args[1], void_p)])

    return sig, codegen


@njit(cache=True)
def next_double(fn, state):
    """One uniform [0, 1) float64, as ``rng.random()`` (addresses from next_double_address)."""
    return _next_double(fn, state)


@njit(cache=True)
def fill_uniform(out, fn, state):
    """``rng.random(out=out)`` for a C-contiguous 2-D float64 ``out``: the same values, in the
    same order (addresses from next_double_address)."""
    for i in range(out.shape[0]):
        for j in range(out.shape[1]):
            out[i, j] = _next_double(fn, state)
