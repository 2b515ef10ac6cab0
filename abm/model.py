"""Moved to :mod:`abm.core.model`: this old path is that module itself (docs/layers.md)."""

import sys

from abm.core import model

sys.modules[__name__] = model
