"""Moved to :mod:`abm.studies.calibrate.noise`: this old path is that module (docs/layers.md)."""

import sys

from abm.studies.calibrate import noise

sys.modules[__name__] = noise
