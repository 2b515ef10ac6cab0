"""Moved to :mod:`abm.core.kernels`: this old path is that module itself (docs/layers.md)."""

import sys

from abm.core import kernels

sys.modules[__name__] = kernels
