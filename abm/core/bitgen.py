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
#: Byte offsets in numpy's bitgen_t (state, next_uint64, next_uint32, next_double: pointers).
_STATE, _NEXT_DOUBLE = 0, 3 * ctypes.sizeof(ctypes.c_void_p)


def next_double_address(rng: np.random.Generator) -> tuple[int, int]:
    """(address of ``next_double``, address of its state) of ``rng``'s BitGenerator, valid
    while ``rng`` lives: read from its ``bitgen_t`` (``bit_generator.capsule``, about two
    microseconds; ``bit_generator.ctypes`` gives the same two, but builds its ctypes
    interface on first use, ~15 us a Generator; a ctypes view of the struct reads its
    fields in ~2 us, the compiled read below in a tenth of that)."""
    return _bitgen_head(_capsule_pointer(rng.bit_generator.capsule, b"BitGenerator"))


@intrinsic
def _load_address(typingctx, address):
    """The pointer-sized word at ``address``, as an integer."""
    sig = types.intp(types.intp)

    def codegen(context, builder, signature, args):
        word = ir.IntType(64)
        return builder.load(builder.inttoptr(args[0], word.as_pointer()))

    return sig, codegen


@njit(cache=True)
def _bitgen_head(bitgen):
    """(next_double, state) of the bitgen_t at address ``bitgen``."""
    return _load_address(bitgen + _NEXT_DOUBLE), _load_address(bitgen + _STATE)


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
