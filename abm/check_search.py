"""Moved to :mod:`abm.studies.check.search`: this old path is that module (docs/layers.md)."""

import sys

from abm.studies.check import search

sys.modules[__name__] = search
