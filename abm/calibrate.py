"""Moved to :mod:`abm.studies.calibrate`: this old path is that module itself (docs/layers.md)."""

import sys

from abm.studies import calibrate

sys.modules[__name__] = calibrate
