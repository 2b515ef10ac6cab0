"""The framework's core: what a scenario is made of, and what every layer above it shares.

The model's parts (agents, traits, adaptation laws, choice rules, games, fields, swarm
measures, the array layer and its compiled helpers, the collector, the model base class and
its reporters), the scenarios registry, parameter parsing and validation, and the
infrastructure the core itself uses and the studies, the pages and the command line share:
errors, atomic writes, folder locks, how an ``abm`` process ends (:mod:`abm.core.exits`),
and the one seam to Mesa's privates (:mod:`abm.core.mesa_compat`). It imports nothing of
the studies, the pages (:mod:`abm.pages`) or the command line (:mod:`abm.cli`):
docs/layers.md, and pyproject.toml's import contracts keep it so.
"""
