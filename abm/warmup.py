"""Compile the scenarios' numba kernels into numba's cache: ``python -m abm.warmup``.

``scripts/bootstrap.sh`` runs it, so that the first ``abm reproduce`` (or sweep, or test
run) of a fresh clone loads its kernels from ``__pycache__`` instead of compiling them.
A kernel is compiled for the argument types of its first call, together with every
compiled function it calls, whatever branches a run takes; so one short run of each
registered scenario, stepped and run (and the results its class names in ``warmup_reads``
read; then one more such run for each parameter set its class's ``warmup_params()`` gives,
for kernels the defaults do not reach), compiles what later runs of it load. Scenarios are
warmed in parallel processes (``--jobs``, default one per core); nothing is written but
numba's cache files. A compiled class that is not a registered scenario's (a scenario's
fast twin that a report section runs, say) is declared in the ``abm.warmup`` entry-point
group (``name = "package.module:Class"``) and warmed in the same way.

numba checks a cached kernel against the file that defines it, not against the files of the
functions it calls: after an update that changed ``models/tracking/sums.py`` but not
``step.py``, the step would load its old compiled sums. So the warm-up first compares a
digest of every source file of the packages it warms (and of ``abm``) with the one it wrote
beside their caches last time, and removes the packages' numba cache files when they differ
(:func:`refresh_caches`).
"""

from __future__ import annotations

import argparse
import hashlib
import importlib
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from importlib.metadata import entry_points
from pathlib import Path

from abm.core.model import build_model, run_model
from abm.core.scenarios import resolve_model, scenario_names

#: Steps each warm-up run makes at most (by step(), then by run()).
STEPS = 3
#: Entry points of compiled model classes to warm besides the registered scenarios'.
GROUP = "abm.warmup"


def extra_classes() -> list[str]:
    """The ``package.module:Class`` references the ``abm.warmup`` group declares."""
    return sorted(ep.value for ep in entry_points(group=GROUP))


def _step_then_run(cls: type, params: dict) -> object:
    """A model of ``cls`` stepped :data:`STEPS` times, then run as many steps more (built
    and run as a sweep builds and runs it, so a plain ``mesa.Model`` warms too)."""
    model = build_model(cls, params, 0)
    for _ in range(STEPS):
        if model.running:
            model.step()
    run_model(model, max_steps=model.steps + STEPS)
    return model


def warm(name: str) -> tuple[str, float]:
    """One scenario (a registered name or a ``package.module:Class``): its model with the
    default parameters, stepped, run and summarised (seconds taken: mostly compiling, or
    loading from the cache)."""
    start = time.perf_counter()
    cls = resolve_model(name)
    model = _step_then_run(cls, {})
    getattr(model, "metrics", dict)()
    for attribute in getattr(cls, "warmup_reads", ()):
        getattr(model, attribute)  # results a compiled function builds on their first read
    # the compiled whole-run path, where a scenario has one (a fresh model: nothing stepped)
    run_model(build_model(cls, {}, 0), max_steps=STEPS)
    for params in getattr(cls, "warmup_params", lambda: ())():  # e.g. a kernel's threads
        _step_then_run(cls, params)
        run_model(build_model(cls, params, 0), max_steps=STEPS)
    return name, time.perf_counter() - start


#: The digest of the sources, written in each package's top ``__pycache__``.
STAMP = "abm-kernel-sources.sha256"


def package_roots(names: list[str]) -> list[Path]:
    """The top package directories of ``abm`` and of the scenarios ``names`` (a scenario
    in a single-file module has no package whose caches could go stale apart from its own
    file, which numba checks itself: it adds none, so no folder around it is walked)."""
    modules = {"abm"} | {resolve_model(n).__module__.split(".")[0] for n in names}
    files = [Path(importlib.import_module(m).__file__).resolve() for m in modules]
    return sorted({f.parent for f in files if f.name == "__init__.py"})


def sources_digest(roots: list[Path]) -> str:
    """SHA-256 of every ``.py`` file under ``roots`` (paths and contents)."""
    h = hashlib.sha256()
    for root in roots:
        for path in sorted(root.rglob("*.py")):
            h.update(str(path.relative_to(root.parent)).encode())
            h.update(path.read_bytes())
    return h.hexdigest()


def refresh_caches(roots: list[Path]) -> int:
    """For each package of ``roots`` whose sources, or ``abm``'s (which its kernels call),
    changed since its digest was last written: remove its numba cache files (``*.nbi``,
    ``*.nbc``), then write the digest. Returns the files removed."""
    framework = Path(__file__).resolve().parent
    removed = 0
    for root in roots:
        digest = sources_digest(sorted({framework, root}))
        stamp = root / "__pycache__" / STAMP
        if stamp.is_file() and stamp.read_text().strip() == digest:
            continue
        for pattern in ("*.nbi", "*.nbc"):
            for path in root.rglob(f"__pycache__/{pattern}"):
                path.unlink(missing_ok=True)
                removed += 1
        stamp.parent.mkdir(exist_ok=True)
        stamp.write_text(digest + "\n")
    return removed


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m abm.warmup", description=__doc__.splitlines()[0]
    )
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="processes")
    more = f"registered names or package.module:Class (default: all, and {GROUP}'s classes)"
    parser.add_argument("scenarios", nargs="*", help=more)
    args = parser.parse_args(argv)
    names = args.scenarios or scenario_names() + extra_classes()
    unknown = sorted(n for n in set(names) - set(scenario_names()) if ":" not in n)
    if unknown:
        print(f"abm.warmup: unknown scenario(s) {unknown}; installed: {scenario_names()}")
        return 2
    start = time.perf_counter()
    removed = refresh_caches(package_roots(names))
    if removed:
        print(f"abm.warmup: the sources changed since the kernels were cached: {removed} "
              "numba cache files removed, compiling again")  # fmt: skip
    try:
        if args.jobs > 1 and len(names) > 1:
            with ProcessPoolExecutor(min(args.jobs, len(names))) as pool:
                done = list(pool.map(warm, names))
        else:
            done = [warm(name) for name in names]
    except Exception as exc:  # a kernel that does not compile: one line, exit 1
        print(f"abm.warmup: failed: {type(exc).__name__}: {exc}")
        return 1
    took = ", ".join(f"{name} {seconds:.1f} s" for name, seconds in done)
    print(f"abm.warmup: kernels compiled or loaded in {time.perf_counter() - start:.1f} s ({took})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
