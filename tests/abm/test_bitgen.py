"""abm.bitgen: compiled draws through a BitGenerator's next_double are numpy's own."""

import ctypes

import numpy as np
import pytest

from abm.bitgen import fill_uniform, next_double, next_double_address


@pytest.mark.parametrize(
    "bit_generator",
    [np.random.PCG64, np.random.PCG64DXSM, np.random.MT19937, np.random.Philox, np.random.SFC64],
)
def test_compiled_draws_are_generator_random_and_move_its_state_alike(bit_generator):
    ours, numpys = (np.random.Generator(bit_generator(7)) for _ in range(2))
    fn, state = next_double_address(ours)
    face = ours.bit_generator.ctypes  # numpy's other door to the same bitgen_t
    assert (fn, state) == (ctypes.cast(face.next_double, ctypes.c_void_p).value, face.state_address)
    out = np.empty((13, 2))
    for _ in range(3):
        fill_uniform(out, fn, state)
        np.testing.assert_array_equal(out, numpys.random((13, 2)))
    assert next_double(fn, state) == numpys.random()
    # interleaved with the Generator's own calls: one stream, one state
    assert ours.random() == numpys.random()
    np.testing.assert_equal(ours.bit_generator.state, numpys.bit_generator.state)


def test_addresses_follow_the_generator_and_a_reseeded_state():
    a, b = np.random.default_rng(1), np.random.default_rng(1)
    assert next_double_address(a) == next_double_address(a)
    assert next_double_address(a) != next_double_address(b)
    fn, state = next_double_address(a)
    a.bit_generator.state = np.random.default_rng(5).bit_generator.state  # same address
    assert next_double(fn, state) == np.random.default_rng(5).random()
