"""Moved to :mod:`abm.studies.check_sensitivity`: this old path is that module (docs/layers.md)."""

import sys

from abm.studies import check_sensitivity

sys.modules[__name__] = check_sensitivity
