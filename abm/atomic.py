"""Moved to :mod:`abm.core.atomic`: this old path is that module itself (docs/layers.md)."""

import sys

from abm.core import atomic

sys.modules[__name__] = atomic
