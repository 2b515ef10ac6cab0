"""Moved to :mod:`abm.core.choice`: this old path is that module itself (docs/layers.md)."""

import sys

from abm.core import choice

sys.modules[__name__] = choice
