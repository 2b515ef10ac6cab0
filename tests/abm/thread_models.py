"""A user's model that starts a non-daemon thread and never stops it (a logger, a socket
watcher written carelessly): ``abm run``, ``sweep`` and ``explore`` must still exit once
their results are written (importable by module path, so worker processes can load it)."""

from __future__ import annotations

import threading
import time

from abm.explore import ExploreSpec, Target
from abm.model import ScenarioModel
from abm.validation import check_number

#: set by nobody: the threads wait on it for ever
_NEVER = threading.Event()


class ThreadModel(ScenarioModel):
    """One step; ``y = a``; its constructor starts a thread that outlives the run (``fail``:
    its step raises KeyError)."""

    def __init__(self, *, a=0.5, fail=False, rng=None):
        super().__init__(rng=rng)
        self.a = check_number("a", a)
        self.fail = bool(fail)
        threading.Thread(target=_NEVER.wait, name="left-by-the-model", daemon=False).start()

    def step(self):
        if self.fail:  # a bug in the user's model (not a usage error)
            raise KeyError("no such robot")
        self.running = False

    def metrics(self):
        return {"y": self.a + 0.01 * float(self.rng.normal())}

    @classmethod
    def explore_spec(cls, quick: bool = False) -> ExploreSpec:
        return ExploreSpec(
            scenario=cls,
            choices={"a": [0.2, 0.5]},
            to_params=dict,
            targets=[Target("Lab", "y", "y", 0.5, 0.05, {})],
            replications=2,
        )


class InterruptedInExecModel(ScenarioModel):
    """Ctrl+C lands while a string ``exec`` runs (as when a dataclass or a namedtuple is
    built during an import): the KeyboardInterrupt the command catches must still give exit
    code 130 under ``python -m`` (CPython 3.12 would otherwise report a death by SIGINT)."""

    def __init__(self, *, rng=None):
        super().__init__(rng=rng)
        exec("raise KeyboardInterrupt", {})

    def step(self):
        self.running = False


class InterruptedInCallbackModel(ScenarioModel):
    """Ctrl+C lands while C code runs a Python callback (as numba's compiler and cache call
    back through ctypes): Python cannot raise it out of the callback, so the command must
    still stop with its one line and 130 rather than print "Exception ignored" and go on."""

    def __init__(self, *, rng=None):
        super().__init__(rng=rng)
        import ctypes

        def interrupted():
            raise KeyboardInterrupt

        ctypes.CFUNCTYPE(None)(interrupted)()
        time.sleep(30)  # the work goes on: the press must land in it

    def step(self):
        self.running = False

    def metrics(self):
        return {"y": 1.0}
