"""Moved to :mod:`abm.core.params`: this old path is that module itself (docs/layers.md)."""

import sys

from abm.core import params

sys.modules[__name__] = params
