"""Moved to :mod:`abm.studies.sensitivity`: this old path is that module itself (docs/layers.md)."""

import sys

from abm.studies import sensitivity

sys.modules[__name__] = sensitivity
