"""Moved to :mod:`abm.core.reporters`: this old path is that module itself (docs/layers.md)."""

import sys

from abm.core import reporters

sys.modules[__name__] = reporters
