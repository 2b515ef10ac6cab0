"""Moved to :mod:`abm.core.exits`: this old path is that module itself (docs/layers.md)."""

import sys

from abm.core import exits

sys.modules[__name__] = exits
