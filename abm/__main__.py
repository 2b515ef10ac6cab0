"""``python -m abm``: the ``abm`` command (:func:`abm.cli.main`)."""

import sys

from abm.cli import main

sys.exit(main())
