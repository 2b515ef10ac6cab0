"""A seed gives the same run to the last bit on any x86-64 CPU (issue 21, point 12).

The digests below were taken on one machine; no product on these paths goes through BLAS
or LAPACK (whose kernels OpenBLAS picks per CPU) and no kernel is compiled with fastmath
(whose reassociation follows the SIMD width numba's target has), so they hold wherever the
suite runs. .ci/run runs this file again with OPENBLAS_CORETYPE=Prescott and
NUMBA_CPU_NAME=generic, the oldest kernels OpenBLAS and numba have.
"""

import hashlib

import numpy as np
import pytest

from models.leaving_room import LeavingRoomModel
from models.tracking import TargetTrackingModel
from models.zero_sum import ZeroSumGameModel


def digest(*arrays) -> str:
    h = hashlib.sha256()
    for a in arrays:
        h.update(np.ascontiguousarray(a, dtype=float).tobytes())
    return h.hexdigest()[:16]


def zero_sum(**params):
    model = ZeroSumGameModel(n_iterations=2000, rng=7, **params)
    model.run()
    frame = model.datacollector.get_model_vars_dataframe()
    return digest(frame.to_numpy(float), model.player_b.traits)


def tracking(shot_model):
    model = TargetTrackingModel(n_robots=20, shot_model=shot_model, rng=3)
    model.run()
    frame = model.datacollector.get_model_vars_dataframe()
    return digest(frame.to_numpy(float), model.swarm.positions, model.swarm.traits)


def leaving_room():
    model = LeavingRoomModel(rng=3)
    model.run()
    return digest(model.datacollector.get_model_vars_dataframe().to_numpy(float))


CASES = {
    "zero-sum paper": (lambda: zero_sum(), "9ccad3897086d07d"),
    "zero-sum classic fp": (
        lambda: zero_sum(eta=1.0, update_order="beliefs-first"),
        "5de6e69397b88dac",
    ),
    "tracking eq47": (lambda: tracking("eq47"), "2613f474a3ccda28"),
    "tracking eq46": (lambda: tracking("eq46"), "7885e100e78169bc"),
    "leaving-room": (leaving_room, "b932abd619c7f87a"),
}


@pytest.mark.parametrize("case", list(CASES))
def test_a_seed_gives_the_same_bits_on_any_cpu(case):
    run, pinned = CASES[case]
    assert run() == pinned
