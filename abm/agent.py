"""Moved to :mod:`abm.core.agent`: this old path is that module itself (docs/layers.md)."""

import sys

from abm.core import agent

sys.modules[__name__] = agent
