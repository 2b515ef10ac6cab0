"""The calibration's pyabc parts draw what pyabc's own defaults draw, to the bit: the model
perturbation kernel whose distributions are built once, and the parameter proposal on
arrays (abm.studies.calibrate.pyabc_parts)."""

# ruff: noqa: NPY002 (pyabc draws from numpy's global state: the tests seed it)
import pickle

import numpy as np
import pandas as pd
from pyabc.transition import ModelPerturbationKernel, MultivariateNormalTransition

from abm.studies.calibrate.pyabc_parts import (
    PROBABILITY_TO_STAY,
    ArrayNormalTransition,
    model_kernel,
)


def test_the_cached_model_kernel_draws_and_weighs_as_pyabcs_default():
    for n in (1, 2, 4):
        ours, theirs = model_kernel(n), ModelPerturbationKernel(n, PROBABILITY_TO_STAY)
        for seed in range(60):
            m = seed % n
            np.random.seed(seed)
            a = [ours.rvs(m) for _ in range(5)]
            np.random.seed(seed)
            b = [theirs.rvs(m) for _ in range(5)]
            assert a == b
            assert [ours.pmf(k, m) for k in range(n)] == [theirs.pmf(k, m) for k in range(n)]
        # the cache is not pickled: a worker builds its own, and draws the same
        copy = pickle.loads(pickle.dumps(ours))
        assert "_rvs" not in copy.__dict__ and copy.probability_to_stay == ours.probability_to_stay
        np.random.seed(3)
        a = [copy.rvs(0) for _ in range(9)]
        np.random.seed(3)
        assert a == [theirs.rvs(0) for _ in range(9)]


def test_the_array_proposal_draws_pyabcs_particles_to_the_bit():
    rng = np.random.default_rng(2)
    for dim in (1, 2, 3):
        X = pd.DataFrame(rng.normal(size=(25, dim)), columns=[f"p{i}" for i in range(dim)])
        w = rng.random(25)
        w /= w.sum()
        ours, theirs = ArrayNormalTransition(), MultivariateNormalTransition()
        ours.fit(X, w)
        theirs.fit(X, w)
        for seed in range(100):
            np.random.seed(seed)
            a = ours.rvs()
            np.random.seed(seed)
            b = theirs.rvs()
            assert list(a) == list(b) == list(X.columns)
            assert [type(v) for v in a.values()] == [type(v) for v in b.values()]
            assert np.array_equal(list(a.values()), list(b.values()))
        assert ours.pdf(a) == theirs.pdf(a)
