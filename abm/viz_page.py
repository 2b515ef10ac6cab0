"""Moved to :mod:`abm.pages.viz_page`: this old path is that module itself (docs/layers.md)."""

import sys

from abm.pages import viz_page

sys.modules[__name__] = viz_page
