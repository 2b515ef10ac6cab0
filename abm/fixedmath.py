"""Moved to :mod:`abm.core.fixedmath`: this old path is that module itself (docs/layers.md)."""

import sys

from abm.core import fixedmath

sys.modules[__name__] = fixedmath
