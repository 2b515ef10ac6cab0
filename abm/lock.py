"""Moved to :mod:`abm.core.lock`: this old path is that module itself (docs/layers.md)."""

import sys

from abm.core import lock

sys.modules[__name__] = lock
