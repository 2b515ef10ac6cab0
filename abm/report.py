"""Moved to :mod:`abm.studies.report`: this old path is that module itself (docs/layers.md)."""

import sys

from abm.studies import report

sys.modules[__name__] = report
