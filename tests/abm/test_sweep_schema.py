"""Issue 29, item 2: results folders keyed by value, with a layout version.

A dataclass parameter that gains a field with a default between two processes reads back
the same rows (the new field at its default) and resumes; a renamed or removed field, a
field without default and a bumped schema version are refused in one line naming the
field; a layout-1 folder (repr-keyed) reads where the reprs still match, says to migrate
where they do not, and migrates in place atomically (killed before or after its commit:
the old folder or the new one); the reader never imports a module a folder names."""

from __future__ import annotations

import dataclasses
import importlib
import json
import os
import re
import subprocess
import sys
import textwrap
import warnings
from pathlib import Path

import pandas as pd
import pytest

from abm.cli import main
from abm.sweep import (
    Sweep,
    SweepDataWarning,
    SweepFolderError,
    read_results,
    read_steps,
    run_sweep,
    storage,
)
from abm.sweep.codec import StoredValueError, canonical, decode, param_cell
from abm.sweep.executors import run_chunk
from abm.sweep.layout import describe, migrate
from abm.sweep.storage import LAYOUT, NeedsMigration, pack_chunk, write_files

HERE = Path(__file__).parent

#: The module of a dataclass parameter and a model taking it; ``{extra}`` is where a
#: version of the class adds, renames or re-versions fields.
MODULE = """
import enum
from dataclasses import dataclass, field

from abm.scenarios import register_dataclass
from sweep_models import ToyModel


@register_dataclass
class Mode(enum.Enum):
    FAST = 1
    SLOW = 2


@register_dataclass
@dataclass(frozen=True)
class Setting:
    a: int = 0
{fields}

class SettingModel(ToyModel):
    def __init__(self, setting=None, rng=None):
        setting = Setting() if setting is None else setting
        if not isinstance(setting, Setting):
            raise ValueError(f"setting must be a Setting; got {{setting!r}}")
        super().__init__(x=setting.a, n_agents=2, n_steps=3, rng=rng)
"""
VERSION_A = "    scale: float = 1.0\n"
GAINED = VERSION_A + '    extra: str = "none"\n'
RENAMED = "    factor: float = 1.0\n"
REQUIRED = "    extra: str = field(kw_only=True)\n"
BUMPED = '    scale: float = field(default=1.0, metadata={"abm_version": 2})\n'

#: A child process: sweep (``run_ids``) or read a folder with the module on its path.
CHILD = """
import dataclasses, json, sys
from abm.sweep import Sweep, read_results, run_sweep
import {module} as m

out, action = sys.argv[1], sys.argv[2]
sweep = Sweep("{module}:SettingModel", {{"setting": [m.Setting(a=0), m.Setting(a=1)]}},
              replications=2, seed=3)
if action != "read":
    s = run_sweep(sweep, out, engine="serial", progress=False, run_ids=json.loads(action))
    print(json.dumps({{"ran": s.ran, "already": s.already_done}}))
df = read_results(out).drop(columns="wall_time")
df["setting"] = [dataclasses.asdict(v) for v in df.setting]
print(df.to_json(orient="records"))
"""


def write_module(folder: Path, name: str, fields: str) -> None:
    (folder / f"{name}.py").write_text(MODULE.format(fields=fields))


def child(folder: Path, name: str, out: Path, action: str) -> list[str]:
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(folder), str(HERE), os.environ.get("PYTHONPATH", "")]),
        "PYTHONDONTWRITEBYTECODE": "1",  # the module is rewritten within the same second
    }
    script = CHILD.format(module=name)
    done = subprocess.run(
        [sys.executable, "-c", script, str(out), action],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    return done.stdout.strip().splitlines()


def test_a_field_gained_between_two_processes_reads_the_same_rows_and_resumes(tmp_path):
    out = tmp_path / "out"
    write_module(tmp_path, "schema_a", VERSION_A)
    ran, rows = child(tmp_path, "schema_a", out, "[0, 1]")  # half the sweep: replication 0
    assert json.loads(ran) == {"ran": 2, "already": 0}
    before = json.loads(rows)
    assert [r["setting"] for r in before] == [{"a": 0, "scale": 1.0}, {"a": 1, "scale": 1.0}]

    write_module(tmp_path, "schema_a", GAINED)  # a new field with a default
    (after,) = child(tmp_path, "schema_a", out, "read")
    after = json.loads(after)
    assert [r["setting"] for r in after] == [{**r["setting"], "extra": "none"} for r in before]
    assert [{**r, "setting": None} for r in after] == [{**r, "setting": None} for r in before]

    ran, rows = child(tmp_path, "schema_a", out, "null")  # resume: only the missing runs
    assert json.loads(ran) == {"ran": 2, "already": 2}
    resumed = json.loads(rows)
    fresh = json.loads(child(tmp_path, "schema_a", tmp_path / "fresh", "null")[1])
    assert resumed[:2] == after and len(resumed) == 4
    assert resumed == fresh  # the resumed runs are those a fresh sweep of today's class gives


# ----------------------------------------------------------------- refusals, in one process


@pytest.fixture
def module(tmp_path, monkeypatch, request):
    """A fresh module of the Setting class, rewritten by ``module.write(fields)``."""
    name = f"schema_{request.node.name[5:25]}".replace("[", "_").replace("]", "_")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.syspath_prepend(str(HERE))

    class Handle:
        def write(self, fields: str):
            """The class as another process would have it (with no rows checked yet)."""
            storage._ROWS_MATCH.clear()
            write_module(tmp_path, name, fields)
            sys.modules.pop(name, None)
            importlib.invalidate_caches()
            self.m = importlib.import_module(name)
            return self.m

        def sweep(self, **kw) -> Sweep:
            values = [self.m.Setting(a=0), self.m.Setting(a=1)]
            return Sweep(self.m.SettingModel, {"setting": values}, seed=3, **kw)

    monkeypatch.setenv("PYTHONDONTWRITEBYTECODE", "1")
    sys.dont_write_bytecode, old = True, sys.dont_write_bytecode
    yield Handle()
    sys.dont_write_bytecode = old
    sys.modules.pop(name, None)


def serial(sweep: Sweep, out: Path, **kw):
    return run_sweep(sweep, out, engine="serial", progress=False, **kw)


def one_line(exc: pytest.ExceptionInfo) -> str:
    text = str(exc.value)
    assert "\n" not in text
    return text


@pytest.mark.parametrize(
    "fields, named",
    [
        (RENAMED, r"Setting\.scale is stored but the class has no field 'scale' \(renamed"),
        ("", r"Setting\.scale is stored but the class has no field 'scale' \(renamed"),
        (
            VERSION_A + "    extra: str = field(kw_only=True)\n",
            r"Setting\.extra is not stored and has no default",
        ),
        (BUMPED, r"the meaning of schema_\w+:Setting\.scale changed .*version 1, now 2"),
    ],
    ids=["renamed", "removed", "no-default", "meaning-changed"],
)
def test_a_changed_field_is_refused_in_one_line_naming_it(tmp_path, module, fields, named):
    module.write(VERSION_A)
    out = tmp_path / "out"
    serial(module.sweep(), out)
    m = module.write(fields)
    with pytest.raises(SweepFolderError) as exc:
        read_results(out)
    assert "sweep.json" in one_line(exc)
    assert re.search(named, str(exc.value)), str(exc.value)
    if fields == RENAMED:
        values = [m.Setting(a=0), m.Setting(a=1)]
        with pytest.raises(SweepFolderError, match=named) as exc:
            serial(Sweep(m.SettingModel, {"setting": values}, seed=3), out)
        one_line(exc)


def test_the_codec_keys_values_by_fields_and_version_and_builds_only_allowed_classes(module):
    m = module.write(VERSION_A)
    value = m.Setting(a=2, scale=0.5)
    ref = f"{m.__name__}:Setting"
    data = param_cell(value)
    assert data == {"dataclass": ref, "version": 1, "fields": {"a": 2, "scale": 0.5}}
    assert canonical(value) == {"dataclass": ref, "fields": {"a": 2, "scale": 0.5}}  # digest kept
    assert param_cell(value, layout=1) == repr(value)
    nested = (value, [m.Setting(a=1, scale=m.Mode.SLOW)], {"mode": m.Mode.FAST})
    back = decode(canonical(nested, version=True))
    assert back == nested and back[1][0].scale is m.Mode.SLOW and type(back) is tuple
    with pytest.raises(StoredValueError, match=r"Mode has no member 'GONE' \(renamed or"):
        decode({"enum": f"{m.__name__}:Mode", "name": "GONE"})
    m2 = module.write(GAINED)
    assert decode(data) == m2.Setting(a=2, scale=0.5, extra="none")
    with pytest.raises(StoredValueError, match=r"Setting is stored at version 3, this code's is 1"):
        decode({**data, "version": 3})
    with pytest.raises(ValueError, match="names the dataclass 'os:system', which is not"):
        decode({**data, "dataclass": "os:system"})


def test_a_cell_naming_a_module_the_design_does_not_use_is_never_imported(tmp_path, module):
    m = module.write(VERSION_A)
    out = tmp_path / "out"
    sweep = module.sweep()
    serial(sweep, out, chunk_size=2)
    marker = tmp_path / "imported"
    (tmp_path / "evil_cell.py").write_text(
        f"import pathlib\npathlib.Path({str(marker)!r}).touch()\n"
    )
    rows, _, _ = run_chunk(sweep.model_cls, [sweep.run(0), sweep.run(1)], None, False)
    rows[1]["setting"] = {"dataclass": "evil_cell:Thing", "version": 1, "fields": {}}
    (old,) = (out / "runs").glob("chunk-*")
    old.unlink()
    write_files(out, pack_chunk(0, 1, rows, None, None, sweep.digest))
    with pytest.warns(SweepDataWarning, match="run 1: setting: .*'evil_cell:Thing', which is not"):
        assert read_results(out).empty
    assert not marker.exists() and "evil_cell" not in sys.modules
    assert m.Setting  # the design's own class was the only one built


# ----------------------------------------------------------------- layout 1 and migration


def layout_1_folder(sweep: Sweep, out: Path, **kw) -> None:
    """A folder as the code before layouts wrote it: no ``layout`` in sweep.json, runs
    cells of dataclass values their repr (what a resume of a layout-1 folder writes)."""
    serial(sweep, out, run_ids=[])
    path = out / "sweep.json"
    manifest = json.loads(path.read_text())
    del manifest["layout"]
    path.write_text(json.dumps(manifest))
    serial(sweep, out, **kw)


def frame(out: Path) -> pd.DataFrame:
    return read_results(out).drop(columns="wall_time")


def test_a_layout_1_folder_reads_migrates_in_place_and_reads_the_same_frame(tmp_path, module):
    module.write(VERSION_A)
    old, new = tmp_path / "old", tmp_path / "new"
    layout_1_folder(module.sweep(replications=2, collect_steps=True), old, chunk_size=2)
    cells = pd.read_parquet(next((old / "runs").glob("chunk-*"))).setting.tolist()
    assert cells[0] == "Setting(a=0, scale=1.0)"  # keyed by repr
    assert describe(old).layout == 1
    serial(module.sweep(replications=2, collect_steps=True), new, chunk_size=2)
    assert describe(new).line().endswith("4 of 4 run(s) stored in 2 chunk(s)")
    read_1, steps_1 = frame(old), read_steps(old)
    pd.testing.assert_frame_equal(read_1, frame(new))  # the values, whatever the layout

    m = module.write(GAINED)  # the reprs no longer match: one line says to migrate
    with pytest.raises(NeedsMigration, match=r"repr of an older class .*--migrate") as exc:
        read_results(old)
    one_line(exc)
    assert "repr of an older class" in describe(old).line()
    sweep = Sweep(m.SettingModel, {"setting": [m.Setting(a=0), m.Setting(a=1)]}, seed=3)
    with pytest.raises(NeedsMigration, match="migrate"):
        serial(dataclasses.replace(sweep, replications=2, collect_steps=True), old)

    assert migrate(old) == 2
    assert json.loads((old / "sweep.json").read_text())["layout"] == LAYOUT == describe(old).layout
    assert len(list((old / "runs").glob("chunk-*"))) == 2
    migrated = frame(old)
    assert migrated.setting.tolist() == [m.Setting(a=i % 2) for i in range(4)]
    pd.testing.assert_frame_equal(migrated.drop(columns="setting"), read_1.drop(columns="setting"))
    pd.testing.assert_frame_equal(read_steps(old), steps_1)
    grown = serial(dataclasses.replace(sweep, replications=3, collect_steps=True), old)
    assert (grown.already_done, grown.ran) == (4, 2)
    assert migrate(old) == 0  # already layout 2


@pytest.mark.parametrize("when", ["before", "after"])
def test_a_migration_killed_at_its_commit_leaves_the_old_or_the_new_folder(tmp_path, module, when):
    module.write(VERSION_A)
    out = tmp_path / "out"
    layout_1_folder(module.sweep(replications=2), out, chunk_size=1)
    before = frame(out)
    name = module.m.__name__
    script = textwrap.dedent(f"""
        import os, signal, sys
        import {name}
        from abm.sweep import layout
        real = layout.write_manifest

        def commit(out, manifest):
            if {when!r} == "after":
                real(out, manifest)
            os.kill(os.getpid(), signal.SIGKILL)

        layout.write_manifest = commit
        layout.migrate(sys.argv[1])
    """)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(map(str, sys.path))}
    done = subprocess.run([sys.executable, "-c", script, str(out)], env=env, timeout=120)
    assert done.returncode == -9
    assert len(list((out / "runs").glob("chunk-*"))) == 8  # old and new runs files side by side
    assert describe(out).layout == (1 if when == "before" else 2)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the other layout's files are skipped, not damage
        pd.testing.assert_frame_equal(frame(out), before)
    assert migrate(out) == (4 if when == "before" else 0)
    assert len(list((out / "runs").glob("chunk-*"))) == 4 and describe(out).layout == 2
    pd.testing.assert_frame_equal(frame(out), before)


def test_abm_folder_prints_the_layout_and_migrates(tmp_path, module, capsys):
    module.write(VERSION_A)
    out = tmp_path / "study" / "runs"
    layout_1_folder(module.sweep(), out, chunk_size=1)
    (tmp_path / "study" / "explore.json").write_text("{}")
    assert main(["folder", str(tmp_path / "study")]) == 0
    printed = capsys.readouterr().out
    assert (
        "explore study, 1 sweep folder(s)" in printed
        and "layout 1 (migrate to 2: --migrate); 2 of 2" in printed
    )
    assert main(["folder", str(tmp_path / "study"), "--migrate"]) == 0
    assert "migrated 2 runs file(s) to layout 2" in capsys.readouterr().out
    assert describe(out).layout == 2
    assert main(["folder", str(tmp_path / "nowhere")]) == 2
    assert "does not exist" in capsys.readouterr().err
