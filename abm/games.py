"""Moved to :mod:`abm.core.games`: this old path is that module itself (docs/layers.md)."""

import sys

from abm.core import games

sys.modules[__name__] = games
