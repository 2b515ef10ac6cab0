"""Moved to :mod:`abm.core.errors`: this old path is that module itself (docs/layers.md)."""

import sys

from abm.core import errors

sys.modules[__name__] = errors
