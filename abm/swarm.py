"""Moved to :mod:`abm.core.swarm`: this old path is that module itself (docs/layers.md)."""

import sys

from abm.core import swarm

sys.modules[__name__] = swarm
