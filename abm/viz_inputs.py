"""Moved to :mod:`abm.pages.viz_inputs`: this old path is that module itself (docs/layers.md)."""

import sys

from abm.pages import viz_inputs

sys.modules[__name__] = viz_inputs
