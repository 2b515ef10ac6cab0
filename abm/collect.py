"""Moved to :mod:`abm.core.collect`: this old path is that module itself (docs/layers.md)."""

import sys

from abm.core import collect

sys.modules[__name__] = collect
