"""Moved to :mod:`abm.studies.condition`: this old path is that module itself (docs/layers.md)."""

import sys

from abm.studies import condition

sys.modules[__name__] = condition
