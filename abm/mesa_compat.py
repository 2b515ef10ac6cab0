"""Moved to :mod:`abm.core.mesa_compat`: this old path is that module itself (docs/layers.md)."""

import sys

from abm.core import mesa_compat

sys.modules[__name__] = mesa_compat
