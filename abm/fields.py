"""Moved to :mod:`abm.core.fields`: this old path is that module itself (docs/layers.md)."""

import sys

from abm.core import fields

sys.modules[__name__] = fields
