"""Moved to :mod:`abm.studies.check.calibrate`: this old path is that module (docs/layers.md)."""

import sys

from abm.studies.check import calibrate

sys.modules[__name__] = calibrate
