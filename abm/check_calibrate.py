"""Moved to :mod:`abm.studies.check_calibrate`: this old path is that module (docs/layers.md)."""

import sys

from abm.studies import check_calibrate

sys.modules[__name__] = check_calibrate
