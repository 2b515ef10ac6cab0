"""The plain reference of Algorithm 4 (now models/tracking/reference.py, re-exported here
for the tests and benchmarks that import it) and the lock-step comparison with the model."""

from __future__ import annotations

import numpy as np

from models.tracking.reference import ReferenceTracking

__all__ = ["ReferenceTracking", "step_in_lock_step"]


def step_in_lock_step(model, ref, steps=None) -> None:
    """Step a TargetTrackingModel and this reference to the mission's end (or for
    ``steps`` steps), loading the model's exact state into the reference before each step:
    the same states and shots each step, positions, traits and F_max equal to rounding
    (1e-7)."""
    while model.running and (steps is None or model.steps < steps):
        ref.load_state(model)
        before = len(ref.shots)
        model.step()
        ref.step()
        assert [str(r.state) for r in model.robots] == ref.state, model.steps
        assert [s["robot"] - 1 for s in model.shots[before:]] == [s[0] for s in ref.shots[before:]]
        np.testing.assert_allclose(model.space.agent_positions, np.c_[ref.x, ref.y], atol=1e-7)
        np.testing.assert_allclose(model.traits, np.array(ref.traits), atol=1e-7)
        np.testing.assert_allclose([r.f_max for r in model.robots], ref.f_max, atol=1e-7)
