"""Moved to :mod:`abm.studies.check`: this old path is that module itself (docs/layers.md)."""

import sys

from abm.studies import check

sys.modules[__name__] = check
