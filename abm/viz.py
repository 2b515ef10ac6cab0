"""Moved to :mod:`abm.pages.viz`: this old path is that module itself (docs/layers.md)."""

import sys

from abm.pages import viz

sys.modules[__name__] = viz
