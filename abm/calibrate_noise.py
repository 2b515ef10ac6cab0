"""Moved to :mod:`abm.studies.calibrate_noise`: this old path is that module (docs/layers.md)."""

import sys

from abm.studies import calibrate_noise

sys.modules[__name__] = calibrate_noise
