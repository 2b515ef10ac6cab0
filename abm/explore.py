"""Moved to :mod:`abm.studies.explore`: this old path is that module itself (docs/layers.md)."""

import sys

from abm.studies import explore

sys.modules[__name__] = explore
