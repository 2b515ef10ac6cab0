"""The studies: what runs a scenario many times and reads the runs (docs/layers.md).

The sweep (:mod:`abm.studies.sweep`), the reading exploration (:mod:`abm.studies.explore`),
sensitivity analysis, calibration, scenario discovery, the search of a reading space, the
checks of each study's verdicts by simulation, and the report of ``abm reproduce``. They
import the core (:mod:`abm.core`), never the pages or the command line. Each old path
(``abm.explore``, ``abm.sweep.storage``, ...) is the moved module itself.
"""
