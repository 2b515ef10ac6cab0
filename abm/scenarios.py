"""Moved to :mod:`abm.core.scenarios`: this old path is that module itself (docs/layers.md)."""

import sys

from abm.core import scenarios

sys.modules[__name__] = scenarios
