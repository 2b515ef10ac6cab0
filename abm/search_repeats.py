"""Moved to :mod:`abm.studies.search_repeats`: this old path is that module (docs/layers.md)."""

import sys

from abm.studies import search_repeats

sys.modules[__name__] = search_repeats
