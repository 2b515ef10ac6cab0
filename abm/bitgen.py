"""Moved to :mod:`abm.core.bitgen`: this old path is that module itself (docs/layers.md)."""

import sys

from abm.core import bitgen

sys.modules[__name__] = bitgen
