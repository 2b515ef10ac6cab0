"""Moved to :mod:`abm.pages.viz_app`: this old path is that module itself (docs/layers.md)."""

import sys

from abm.pages import viz_app

sys.modules[__name__] = viz_app
