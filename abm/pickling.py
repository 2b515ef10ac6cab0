"""Moved to :mod:`abm.core.pickling`: this old path is that module itself (docs/layers.md)."""

import sys

from abm.core import pickling

sys.modules[__name__] = pickling
