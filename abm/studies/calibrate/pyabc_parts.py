"""pyabc's parts with their per-particle pandas and scipy.stats set-up taken out, the same
draws: the model perturbation kernel with its distributions built once and the parameter
proposal on arrays (imports pyabc: imported only where a calibration runs). A room
particle's mission is about 1 ms; pyabc's own set-up per particle was about as much."""

from __future__ import annotations

from typing import Any

import numpy as np
from pyabc.parameters import Parameter
from pyabc.transition import ModelPerturbationKernel, MultivariateNormalTransition

#: pyabc's own default for ABCSMC's model perturbation (``ABCSMC.__init__``)
PROBABILITY_TO_STAY = 0.7


class CachedModelKernel(ModelPerturbationKernel):
    """pyabc's :class:`~pyabc.transition.ModelPerturbationKernel` whose discrete
    distribution per source model is built once per process: pyabc builds a scipy.stats
    ``rv_discrete`` at every model proposal and every weight's pmf (about 0.8 ms each, its
    docstrings assembled, more than a room mission). The distribution draws from numpy's
    global state whenever it was built, so the proposals are the same draws. The cache is
    not pickled: a worker builds its own."""

    def _get_discrete_rv(self, m: int) -> Any:
        cache = self.__dict__.setdefault("_rvs", {})
        if m not in cache:
            cache[m] = super()._get_discrete_rv(m)
        return cache[m]

    def __getstate__(self) -> dict[str, Any]:
        return {k: v for k, v in self.__dict__.items() if k != "_rvs"}


def model_kernel(n_models: int) -> CachedModelKernel:
    """The kernel ABCSMC would make for ``n_models`` models, cached."""
    return CachedModelKernel(n_models, probability_to_stay=PROBABILITY_TO_STAY)


class ArrayNormalTransition(MultivariateNormalTransition):
    """pyabc's default parameter proposal (:class:`~pyabc.transition.MultivariateNormalTransition`)
    drawing a particle on arrays: the same index and perturbation drawn from numpy's global
    state in the same order, the same sum (pyabc adds the perturbation to a pandas row)."""

    def fit(self, X: Any, w: np.ndarray) -> None:
        super().fit(X, w)
        self._names = list(X.columns)  # a pandas Index of strings iterates slowly

    def rvs_single(self) -> Parameter:
        # pyabc draws from numpy's global state, which each calibration job seeds
        ind = np.random.choice(self._range, p=self.w, replace=True)  # noqa: NPY002
        step = np.random.multivariate_normal(np.zeros(self.cov.shape[0]), self.cov)  # noqa: NPY002
        return Parameter(dict(zip(self._names, (self._X_arr[ind] + step).tolist(), strict=True)))
