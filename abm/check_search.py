"""Moved to :mod:`abm.studies.check_search`: this old path is that module (docs/layers.md)."""

import sys

from abm.studies import check_search

sys.modules[__name__] = check_search
