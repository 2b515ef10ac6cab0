"""Moved to :mod:`abm.core.laws`: this old path is that module itself (docs/layers.md)."""

import sys

from abm.core import laws

sys.modules[__name__] = laws
