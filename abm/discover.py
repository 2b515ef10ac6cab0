"""Moved to :mod:`abm.studies.discover`: this old path is that module itself (docs/layers.md)."""

import sys

from abm.studies import discover

sys.modules[__name__] = discover
