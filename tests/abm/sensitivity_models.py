"""Models for the null factor's calibration: a real effect, a factor that does nothing, and
a factor that only shifts the random stream, on one noisy output."""

from __future__ import annotations

from abm.model import ScenarioModel
from abm.validation import check_number


class StreamModel(ScenarioModel):
    """One step; ``y = slope * effect + noise * N(0, 1)``. ``inert`` is taken and ignored;
    ``shift`` above 0.5 makes one extra draw before ``y``'s (the output's distribution is
    unchanged, only the random stream moves on)."""

    def __init__(self, *, effect=0.5, inert=0.5, shift=0.0, slope=0.0, noise=1.0, rng=None):
        super().__init__(rng=rng)
        self.effect = check_number("effect", effect)
        self.inert = check_number("inert", inert)
        self.shift = check_number("shift", shift)
        self.slope = check_number("slope", slope)
        self.noise = check_number("noise", noise, low=0)

    def step(self):
        self.running = False

    def metrics(self):
        if self.shift > 0.5:
            self.rng.normal()  # one extra draw: the stream shifts, nothing else
        return {"y": self.slope * self.effect + self.noise * float(self.rng.normal())}


def probe_of(model_cls: type) -> type:
    """``model_cls`` with two more parameters: ``ignored`` (taken, never used) and ``shift``
    (above 0.5 the run's seed passes through one draw first: another random stream, the
    same distribution). Every other parameter is the model's own."""
    import inspect

    import numpy as np

    class Probe(model_cls):
        def __init__(self, *, ignored=0.5, shift=0.0, rng=None, **params):
            if shift > 0.5:
                rng = int(np.random.default_rng(rng).integers(2**62))
            super().__init__(rng=rng, **params)

    sig = inspect.signature(model_cls.__init__)
    extra = [
        inspect.Parameter(n, inspect.Parameter.KEYWORD_ONLY, default=d)
        for n, d in (("ignored", 0.5), ("shift", 0.0))
    ]
    params = list(sig.parameters.values())
    Probe.__init__.__signature__ = sig.replace(parameters=[params[0], *extra, *params[1:]])
    Probe.__name__ = Probe.__qualname__ = f"Probe{model_cls.__name__}"
    return Probe
