"""The streams sampler: particle j is the first accepted attempt of its own seeded stream,
whatever the number of workers, and every worker gets a task in each wave."""

# ruff: noqa: NPY002 (pyabc draws from numpy's global state: the sampler seeds it)
import cloudpickle
import numpy as np
import pytest

from abm.studies.calibrate.run import _streams, scheduled


class _Particle:
    def __init__(self, value, accepted):
        self.value, self.accepted = value, accepted


def _simulate_one(rate=0.15):
    x = float(np.random.random())
    return _Particle(x, x < rate)


class _Map:
    """map, counting the tasks of each call."""

    def __init__(self):
        self.calls = []

    def __call__(self, fn, tasks):
        tasks = list(tasks)
        self.calls.append(len(tasks))
        self.attempts = getattr(self, "attempts", 0) + sum(map(len, tasks))
        return map(fn, tasks)


def _run(slots, n=6, cap=10_000, rate=0.15, t=0, with_map=False):
    m = _Map()
    out, waves = _streams(m, cloudpickle.dumps(lambda: _simulate_one(rate)), 7, t, n, cap, slots)
    picked = [([p.value for p in s.all_particles], count, ok) for s, count, ok in out]
    return (picked, waves, m) if with_map else (picked, waves, m.calls)


@pytest.mark.parametrize("slots", [2, 3, 6, 7, 64])
def test_the_particles_do_not_depend_on_the_workers(slots):
    one, _, _ = _run(1)
    many, waves, calls = _run(slots)
    assert many == one
    assert len(calls) == waves and all(c >= min(slots, 6) for c in calls)


def test_each_particle_is_its_streams_first_acceptance_and_counts_its_attempts():
    picked, _, _ = _run(64)
    for j, (values, count, ok) in enumerate(picked):
        assert ok and count == len(values)
        # the stream's own draws, one attempt at a time
        stream = []
        for k in range(count):
            ss = np.random.SeedSequence(7, spawn_key=(1, j, k))
            np.random.seed(ss.generate_state(4))
            stream.append(float(np.random.random()))
        # pyabc's sample lists its accepted particle first, then the rejected in order
        assert values == stream[-1:] + stream[:-1]
        assert stream[-1] < 0.15 and all(v >= 0.15 for v in stream[:-1])
    # another generation draws other streams
    assert _run(64, t=1)[0] != picked


def test_a_stream_that_never_accepts_stops_at_the_cap():
    picked, _, _ = _run(5, n=3, cap=7, rate=0.0)
    assert [(count, ok) for _, count, ok in picked] == [(7, False)] * 3


@pytest.mark.parametrize("slots", [1, 2, 3, 6, 64])
def test_the_replay_runs_what_the_sampler_runs(slots):
    """scheduled() replays a generation from its particles' attempts: the streams sampler's
    waves and attempts run (speculative ones included) as _streams ran them; the jobs
    sampler's busiest worker when each particle is one job."""
    picked, waves, m = _run(slots, n=9, with_map=True)
    attempts = [count for _, count, _ in picked]
    length, run = scheduled(attempts, slots, "streams")
    assert run == m.attempts and length >= waves and length * slots >= run
    jobs, total = scheduled(attempts, slots, "jobs")
    assert total == sum(attempts)
    assert jobs >= max(attempts) and jobs * slots >= total
    if slots == 1:
        assert jobs == length == total == run
    if slots >= 9:
        assert jobs == max(attempts) and length < jobs
