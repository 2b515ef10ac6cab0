"""Moved to :mod:`abm.studies.search`: this old path is that module itself (docs/layers.md)."""

import sys

from abm.studies import search

sys.modules[__name__] = search
