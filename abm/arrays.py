"""Moved to :mod:`abm.core.arrays`: this old path is that module itself (docs/layers.md)."""

import sys

from abm.core import arrays

sys.modules[__name__] = arrays
