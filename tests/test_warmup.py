"""python -m abm.warmup: the kernels compiled (or loaded) by one short run of a scenario."""

from __future__ import annotations

from abm import warmup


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
