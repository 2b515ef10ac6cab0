"""Moved to :mod:`abm.pages.page`: this old path is that module itself (docs/layers.md)."""

import sys

from abm.pages import page

sys.modules[__name__] = page
