"""Moved to :mod:`abm.studies.sweep`: this old path is that package itself, and each old
submodule path (``abm.sweep.storage``, ...) is the moved submodule (docs/layers.md)."""

import importlib
import sys

from abm.studies import sweep

sys.modules[__name__] = sweep
for _name in sweep.SUBMODULES:  # else `import abm.sweep.storage` loads storage a second time
    sys.modules[f"{__name__}.{_name}"] = importlib.import_module(f"{sweep.__name__}.{_name}")
