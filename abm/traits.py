"""Moved to :mod:`abm.core.traits`: this old path is that module itself (docs/layers.md)."""

import sys

from abm.core import traits

sys.modules[__name__] = traits
