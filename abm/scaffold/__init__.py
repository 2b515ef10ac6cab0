"""``abm new NAME``: a ready scenario package for a scenario of your own, outside this
repository.

The package (``./NAME``) has its own ``pyproject.toml`` registering the model in the
``abm.scenarios`` group and its report section in ``abm.reproduce``, so ``pip install -e
NAME`` makes ``abm list``, ``abm run``, ``abm sweep``, ``abm viz``, ``abm explore`` and
``abm reproduce`` know it; and its tests pass as written. The model is built from the
framework (``PersonalityAgent``, ``DriftLaw``, ``LogisticRule``, ``SwarmArrays``,
``trait_reporters``) after one of the templates:

- ``game`` (the default): a prisoner's dilemma whose players' traits ``cooperation`` and
  ``defection`` learn from their payoffs, on a Mesa space of the chosen kind (``--space``:
  an ``OrthogonalMooreGrid``, a ``ContinuousSpace`` or a ``Network``);
- ``grid``: grazers moving on an ``OrthogonalMooreGrid`` whose grass, a ``PropertyLayer``,
  regrows;
- ``swarm``: a swarm in Mesa's continuous space whose traits ``cohesion`` and
  ``separation`` learn whether company pays.

Each model declares its outputs once (the class attribute ``outputs``: keys of its
``metrics()`` and columns of its collected frame), which its tests and its report section
read, so that an edit dropping one fails a test naming the output and the model; each
declares its reading space next to itself (the classmethod ``explore_spec``) with one
target known exactly, and pickles (its tests check that a copy goes on to the same run).

The name must make a Python package (``-`` becomes ``_``) and a project name (PEP 508):
ASCII letters, digits, ``_`` and ``-``, starting with a letter and ending in a letter or
digit, not a Python keyword. ``my-swarm`` is accepted: the project and the scenario are
``my-swarm``, the package ``my_swarm``.
"""

from __future__ import annotations

import importlib.util
import keyword
import os
import re
import shutil
import tempfile
from importlib.metadata import entry_points
from pathlib import Path
from types import ModuleType

from abm.errors import UsageError
from abm.scaffold import common, game, grid, swarm
from abm.scaffold.game import SPACES

TEMPLATES = ("game", "grid", "swarm")
_TEMPLATE: dict[str, ModuleType] = {"game": game, "grid": grid, "swarm": swarm}
#: The space each template other than the game runs on (the game's is --space's).
_OWN_SPACE = {"grid": "grid", "swarm": "continuous"}
#: A name accepted: a project name (PEP 508: letters, digits, '.', '_', '-', starting and
#: ending in a letter or digit) that is a Python identifier once '-' is '_' (so no '.'),
#: starting with a letter (a leading '_' or digit makes neither).
_NAME = re.compile(r"[A-Za-z](?:[A-Za-z0-9_-]*[A-Za-z0-9])?")
#: Longest name accepted (the folder, and its staging folder, must make a file name).
MAX_NAME = 64
_ACCEPTED = (
    "ASCII letters, digits, '_' and '-', starting with a letter and ending in a letter or "
    "digit, not a Python keyword (a package name once '-' is '_', and a project name)"
)


def package_name(name: str) -> str:
    """The import name of a scenario called ``name`` ('-' becomes '_'), or ValueError (one
    line saying what is accepted)."""
    if not isinstance(name, str) or _NAME.fullmatch(name) is None:
        raise UsageError(f"name must be {_ACCEPTED}; got {name!r:.80}")
    if len(name) > MAX_NAME:
        raise UsageError(f"name must be at most {MAX_NAME} characters; got {len(name)}")
    pkg = name.replace("-", "_")
    if keyword.iskeyword(pkg):
        raise UsageError(f"name must be {_ACCEPTED}; got {name!r}, a keyword")
    return pkg


def class_name(pkg: str) -> str:
    """``my_swarm`` -> ``MySwarmModel``."""
    return "".join(p[:1].upper() + p[1:] for p in pkg.split("_") if p) + "Model"


def check_new(name: str, where: Path) -> tuple[str, Path]:
    """The package name and target folder of ``abm new name``; ValueError (one line) for a
    bad name, an existing folder, a module or a scenario of that name already installed."""
    pkg = package_name(name)
    target = Path(where) / name
    try:
        taken = target.exists() or target.is_symlink()
    except OSError as exc:  # e.g. a folder that cannot be read
        raise UsageError(f"cannot write in {str(target.parent)!r}: {exc.strerror}") from None
    if taken:
        raise UsageError(f"{str(target)!r} already exists; choose another name or folder")
    if name in {ep.name for ep in entry_points(group="abm.scenarios")}:
        raise UsageError(f"a scenario named {name!r} is already installed (see abm list)")
    try:
        found = importlib.util.find_spec(pkg)
    except (ImportError, ValueError):
        found = None
    if found is not None:
        raise UsageError(
            f"a module named {pkg!r} is already importable ({found.origin}); the package "
            "would clash with it: choose another name"
        )
    return pkg, target


def render(name: str, space: str | None = None, template: str = "game") -> dict[str, str]:
    """The files of the package ``name`` after ``template`` (relative path -> text); the game
    runs on ``space`` (default: a grid), the other templates on their own space."""
    space = _space_of(template, space)
    pkg = package_name(name)
    tpl = _TEMPLATE[template]
    subs = {
        "__TITLE_TAIL__": tpl.REPORT["__TITLE__"].replace("__NAME__: ", ""),
        **tpl.REPORT,
        "__DESCRIPTION__": tpl.DESCRIPTION,
        "__README_WHAT__": tpl.README_WHAT,
        "__README_AGENT__": tpl.README_AGENT,
        "__RUN_EXAMPLE__": tpl.RUN_EXAMPLE,
        "__BAD_PARAMS__": tpl.BAD_PARAMS,
    }
    if template == "game":
        parts = game.SPACE[space]
        subs |= {
            "__AGENT_IMPORT__": parts["agent_import"],
            "__AGENT_BASE__": parts["agent_base"],
            "__AGENT_INIT__": parts["agent_init"],
            "__MOVE__\n": parts["move"],
            "__SPACE_IMPORT__": parts["space_import"],
            "__SPACE_FROM__": parts["space_from"],
            "__ERRORS_IMPORT__": parts["errors_import"],
            "__SIGNATURE__": parts["signature"],
            "__ARGS_DOC__": parts["args_doc"],
            "__CHECKS__": parts["checks"],
            "__RANGES__": parts["ranges"],
            "__BUILD__": parts["build"],
            "__EXTRA_MAX__": parts["extra_max"],
            "__N_RANGE__": parts["n_range"],
            "__SPACE__": game.SPACE_NAMES[space],
        }
    subs |= {"__CLASS__": class_name(pkg), "__PKG__": pkg, "__NAME__": name}
    files = {
        "pyproject.toml": common.PYPROJECT,
        "README.md": common.README,
        f"{pkg}/__init__.py": common.INIT,
        f"{pkg}/agents.py": tpl.AGENTS,
        f"{pkg}/model.py": tpl.MODEL,
        f"{pkg}/report.py": common.REPORT,
        f"tests/test_{pkg}.py": common.TEST_HEAD + tpl.TESTS,
    }
    out = {}
    for path, text in files.items():
        for key, value in subs.items():  # in order: a value may hold a later key
            text = text.replace(key, value)
        out[path] = text
    return out


def _space_of(template: str, space: str | None) -> str:
    """The space a package after ``template`` runs on, or ValueError."""
    if template not in TEMPLATES:
        raise UsageError(f"--template must be one of {', '.join(TEMPLATES)}; got {template!r}")
    if space is not None and space not in SPACES:
        raise UsageError(f"--space must be one of {', '.join(SPACES)}; got {space!r}")
    own = _OWN_SPACE.get(template)
    if own is None:
        return space or "grid"
    if space not in (None, own):
        raise UsageError(
            f"--space {space} does not go with --template {template}, whose model runs on a "
            f"{game.SPACE_NAMES[own]}; --space chooses the game template's space"
        )
    return own


def write_package(
    name: str, *, space: str | None = None, template: str = "game", where: str | Path = "."
) -> Path:
    """Write the scenario package ``name`` after ``template`` (the game on ``space``) into
    ``where/name`` (whole or not at all: the files are written to a fresh folder beside it,
    renamed into place) and return it. Nothing is written when a check refuses."""
    _space_of(template, space)
    _, target = check_new(name, Path(where))
    files = render(name, space, template)
    try:
        staging = Path(tempfile.mkdtemp(prefix=f".{name}-", dir=target.parent))
    except OSError as exc:
        raise UsageError(f"cannot write in {str(target.parent)!r}: {exc.strerror}") from None
    try:
        for path, text in files.items():
            file = staging / path
            file.parent.mkdir(parents=True, exist_ok=True)
            file.write_text(text)
        staging.chmod(0o777 & ~_umask())
        os.rename(staging, target)  # refuses a target made meanwhile (non-empty) or a file
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    return target


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask
