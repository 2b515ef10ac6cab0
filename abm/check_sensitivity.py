"""Moved to :mod:`abm.studies.check.sensitivity`: this old path is that module (docs/layers.md)."""

import sys

from abm.studies.check import sensitivity

sys.modules[__name__] = sensitivity
