"""Replicated parameter sweeps: a full factorial design (or an explicit list of design
points) run on one core, local processes or a dask cluster, streamed to a Parquet folder
chunk by chunk, verified and resumable after a kill.

A sweep is data (as in Mesa's ``batch_run``, NetLogo's BehaviorSpace and Agents.jl's
``paramscan``): a model class or scenario name, a dict of parameter -> value or list of
values, a number of replications and one root seed. Run ``i`` of the design gets the seed
``SeedSequence(root).spawn(...)[i]`` turned into an integer, so ``Model(**params, rng=seed)``
alone reproduces it (:func:`rerun`; for any model, ``abm.core.model.build_model`` and
``run_model``: a plain ``mesa.Model`` runs as ``mesa.batch_run`` runs it). What a results
folder guarantees is in docs/results-folder.md.

One module per seam: :mod:`~abm.studies.sweep.codec` (values as exact JSON and as cells, keyed
by value), :mod:`~abm.studies.sweep.design` (design and seeds), :mod:`~abm.studies.sweep.identity`
(canonical identity and digest), :mod:`~abm.studies.sweep.executors` (where runs execute),
:mod:`~abm.studies.sweep.tables` (tables as Parquet bytes, every value kept),
:mod:`~abm.studies.sweep.storage` (folder layout and integrity),
:mod:`~abm.studies.sweep.layout` (which
layout a folder holds; migration), :mod:`~abm.studies.sweep.reading` (tables back) and
:mod:`~abm.studies.sweep.runner` (the loop).
"""

import pkgutil

from abm.studies.sweep.design import FORMAT, Design, Run, Sweep, run_seed
from abm.studies.sweep.executors import (
    ENGINES,
    ERROR,
    OK,
    SerialExecutor,
    execute,
    open_executor,
    reuse_pool,
    run_chunk,
)
from abm.studies.sweep.identity import canonical, decode, digest
from abm.studies.sweep.reading import (
    SweepDataWarning,
    read_agents,
    read_results,
    read_steps,
    resume_seed,
)
from abm.studies.sweep.runner import (
    CHUNK_SECONDS,
    MAX_CHUNK,
    IncompleteSweep,
    SweepSummary,
    rerun,
    run_sweep,
    sweep,
)
from abm.studies.sweep.storage import MANIFEST, SweepFolderError, folder_lock

#: every submodule by name (the old path abm.sweep names each: abm/sweep/__init__.py)
SUBMODULES = tuple(sorted(m.name for m in pkgutil.iter_modules(__path__)))

__all__ = [
    "CHUNK_SECONDS",
    "ENGINES",
    "ERROR",
    "FORMAT",
    "MANIFEST",
    "MAX_CHUNK",
    "OK",
    "Design",
    "IncompleteSweep",
    "Run",
    "SerialExecutor",
    "Sweep",
    "SweepDataWarning",
    "SweepFolderError",
    "SweepSummary",
    "canonical",
    "decode",
    "digest",
    "execute",
    "folder_lock",
    "open_executor",
    "read_agents",
    "read_results",
    "read_steps",
    "rerun",
    "resume_seed",
    "reuse_pool",
    "run_chunk",
    "run_seed",
    "run_sweep",
    "sweep",
]
