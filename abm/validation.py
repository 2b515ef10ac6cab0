"""Moved to :mod:`abm.core.validation`: this old path is that module itself (docs/layers.md)."""

import sys

from abm.core import validation

sys.modules[__name__] = validation
