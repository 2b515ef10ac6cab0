"""python -m abm.warmup: the kernels compiled (or loaded) by one short run of a scenario."""

from __future__ import annotations

import pytest

from abm import warmup

refresh_caches = warmup.refresh_caches  # (the fixture below stubs the module's)


@pytest.fixture(autouse=True)
def _keep_the_caches(monkeypatch):
    """The suite's own kernels stay cached (refresh_caches has its own test below)."""
    monkeypatch.setattr(warmup, "refresh_caches", lambda roots: 0)


def test_warmup_compiles_the_scenarios_kernels(capsys):
    from models.zero_sum import kernel

    assert warmup.main(["--jobs", "1", "zero-sum"]) == 0
    out = capsys.readouterr().out.strip().splitlines()
    assert len(out) == 1 and out[0].startswith("abm.warmup: kernels compiled or loaded in")
    assert "zero-sum" in out[0]
    # the whole-run kernel has a compiled specialisation in this process
    assert kernel.play.signatures


def test_warmup_reads_what_a_scenario_names_so_that_its_compiled_builder_is_cached(
    capsys, monkeypatch
):
    from models.leaving_room import LeavingRoomModel, kernel

    assert LeavingRoomModel.warmup_reads == ("games",)
    reads = []
    games = LeavingRoomModel.games

    def counted(model):
        reads.append(model)
        return games.fget(model)

    monkeypatch.setattr(LeavingRoomModel, "games", property(counted))
    assert warmup.main(["--jobs", "1", "leaving-room"]) == 0
    assert "leaving-room" in capsys.readouterr().out
    assert len(reads) == 1 and kernel.game_table.signatures


def test_warmup_refuses_an_unknown_scenario_in_one_line(capsys):
    assert warmup.main(["--jobs", "1", "no-such-scenario"]) == 2
    out = capsys.readouterr().out.strip().splitlines()
    assert len(out) == 1
    assert out[0].startswith("abm.warmup: unknown scenario(s) ['no-such-scenario']; installed:")
    assert "'zero-sum'" in out[0]


def test_stale_kernel_caches_are_removed_when_a_package_source_changes(tmp_path):
    """numba checks a cached kernel against its own file only: a kernel whose callee in
    another file changed would load its old code. The warm-up clears a package's caches
    when any of its sources (or abm's) changed since it last looked."""
    pkg = tmp_path / "pkg"
    (pkg / "__pycache__").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "sums.py").write_text("A = 1\n")

    def cache_files():
        for name in ("step.kernel-10.py312.nbi", "step.kernel-10.py312.1.nbc"):
            (pkg / "__pycache__" / name).write_bytes(b"x")

    cache_files()
    assert refresh_caches([pkg]) == 2  # no digest yet: cleared, digest written
    cache_files()
    assert refresh_caches([pkg]) == 0  # nothing changed: kept
    assert len(list((pkg / "__pycache__").glob("*.nb?"))) == 2
    (pkg / "sums.py").write_text("A = 2\n")  # a callee's file changed
    assert refresh_caches([pkg]) == 2
    assert not list((pkg / "__pycache__").glob("*.nb?"))
    assert (pkg / "__pycache__" / warmup.STAMP).is_file()


def test_warmup_runs_the_parameter_sets_a_scenario_adds(capsys, monkeypatch):
    """tracking's warmup_params: a swarm of three chunks on two threads, so the bootstrap
    compiles the pooled kernels (none on a machine of one thread)."""
    from abm.core import threads as T
    from models.tracking import TargetTrackingModel
    from models.tracking.sums import pair_worker

    (params,) = TargetTrackingModel.warmup_params()
    assert params["threads"] == 2 and params["n_robots"] > 2 * 512
    assert warmup.main(["--jobs", "1", "tracking"]) == 0
    assert "tracking" in capsys.readouterr().out
    assert pair_worker.signatures  # compiled (or loaded) by the warm-up's pooled run
    monkeypatch.setattr(T, "available_threads", lambda: 1)
    monkeypatch.setattr("models.tracking.model.available_threads", lambda: 1)
    assert TargetTrackingModel.warmup_params() == ()


def test_the_warmup_group_adds_compiled_classes_no_scenario_reaches(capsys):
    """The report runs the fast foraging twin; the registered foraging scenario is the plain
    model, so its kernels are warmed through the ``abm.warmup`` entry-point group (by
    default, with the scenarios) or named as ``package.module:Class``."""
    from models.foraging import fast

    ref = "models.foraging.fast:FastForagingModel"
    assert ref in warmup.extra_classes()
    assert warmup.main(["--jobs", "1", ref]) == 0
    assert ref in capsys.readouterr().out
    assert fast.forage_step.signatures


def test_a_plain_mesa_model_warms_as_module_class_and_no_folder_around_it_is_walked(
    tmp_path, monkeypatch, capsys
):
    """A tutorial's mesa.Model (``seed=``, no ``run()``) is built and run as a sweep runs
    it; a single-file module adds no package root, so its folder is never walked."""
    (tmp_path / "coins.py").write_text(
        "import mesa\n\n"
        "class Coin(mesa.Agent):\n"
        "    def step(self):\n"
        "        self.heads = getattr(self, 'heads', 0) + (self.random.random() < 0.5)\n\n"
        "class CoinModel(mesa.Model):\n"
        "    def __init__(self, n=10, seed=None):\n"
        "        super().__init__(seed=seed)\n"
        "        Coin.create_agents(self, n)\n\n"
        "    def step(self):\n"
        "        self.agents.shuffle_do('step')\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    assert warmup.main(["--jobs", "1", "coins:CoinModel"]) == 0
    assert "coins:CoinModel" in capsys.readouterr().out
    roots = warmup.package_roots(["coins:CoinModel"])
    assert [r.name for r in roots] == ["abm"]
