"""A user's model whose ``step()`` raises at a chosen step (importable by module path, so
the command's subprocesses and worker processes can load it): ``abm run``, ``sweep``,
``explore`` and ``calibrate`` must name the model and the step in one line, exit 1, and show
the traceback only when asked (tests/abm/test_error_contract.py)."""

from __future__ import annotations

import numpy as np

from abm.explore import ExploreSpec, Target
from abm.model import ScenarioModel
from abm.validation import check_choice, check_int, check_number

#: What ``fail`` selects: the line of the user's step that raises, and the error it gives.
FAILURES = {
    "none": None,
    "value": ValueError,  # int("twelve")
    "key": KeyError,  # {}["robot"]
    "shape": ValueError,  # np.ones(3) + np.ones(4): operands could not be broadcast
    # Ctrl+C while a pybind11 extension is imported (matplotlib's ft2font, imported lazily)
    "interrupted-import": ImportError,  # "initialization failed", the interrupt its cause
}


def fail_now(fail: str) -> None:
    """Raise the failure ``fail`` names (nothing for "none"), as a user's buggy line would."""
    if fail == "value":
        int("twelve")
    elif fail == "key":
        _ = {}["robot"]
    elif fail == "shape":
        _ = np.ones(3) + np.ones(4)
    elif fail == "interrupted-import":
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as exc:  # what pybind11's module init does with it
            raise ImportError("initialization failed") from exc


#: The one number explore and calibrate score: y = a, near 0.5.
TARGET = Target("Lab", "y", "y", 0.5, 0.05, {})


class FailingModel(ScenarioModel):
    """``y = a`` after ``steps`` steps; with ``fail`` other than "none", step ``at`` raises
    (``at=0``: the constructor raises); only where ``a > fail_above``."""

    #: The failure explore and calibrate run (their specs fix it; a subclass sets another),
    #: and the ``a`` above which it fails.
    explore_fail = "value"
    explore_fail_above = -1.0

    def __init__(self, *, a=0.5, fail="none", at=3, steps=5, fail_above=-1.0, rng=None):
        super().__init__(rng=rng)
        self.a = check_number("a", a, low=0, high=1)
        self.fail = check_choice("fail", fail, FAILURES)
        self.at = check_int("at", at, low=0)
        self.n_steps = check_int("steps", steps, low=1)
        if self.a <= check_number("fail_above", fail_above):
            self.fail = "none"
        if self.at == 0:
            fail_now(self.fail)

    def step(self):
        if self.steps == self.at:
            fail_now(self.fail)
        self.running = self.steps < self.n_steps

    def metrics(self):
        return {"y": self.a + 0.01 * float(self.rng.normal())}

    @classmethod
    def explore_spec(cls, quick: bool = False) -> ExploreSpec:
        """Two readings (the failing step 2 or 3), one run each, scored on ``y``."""
        fixed = {"fail": cls.explore_fail, "fail_above": cls.explore_fail_above}
        return ExploreSpec(cls, {"at": [2, 3]}, dict, [TARGET], fixed=fixed, replications=1)


class KeyFailingModel(FailingModel):
    """Its explore and calibrate runs raise KeyError."""

    explore_fail = "key"


class ShapeFailingModel(FailingModel):
    """Its explore and calibrate runs raise numpy's shape error (a ValueError)."""

    explore_fail = "shape"


class EdgeFailingModel(FailingModel):
    """Its runs fail (ValueError) only where ``a > 0.7``: away from a calibration's pilot
    (the quartiles and centre of a = 0.2:0.8), inside its prior."""

    explore_fail_above = 0.7


class WorkingModel(FailingModel):
    """Its explore and calibrate runs never fail (a usage error must still be one line)."""

    explore_fail = "none"
