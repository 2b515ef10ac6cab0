"""The Solara app ``abm viz`` serves for a scenario without an ``app.py``: the generic page
(:func:`abm.viz_page.scenario_page`) of the scenario named in the environment variable
``ABM_VIZ_SCENARIO`` (a registered name or ``package.module:Class``). ``abm viz`` runs it
as a module (``solara run abm.viz_app``): no app file is written anywhere."""

from __future__ import annotations

import os

from abm.pages.viz import SCENARIO_VARIABLE
from abm.pages.viz_page import scenario_page

if not os.environ.get(SCENARIO_VARIABLE):
    raise RuntimeError(f"{SCENARIO_VARIABLE} names no scenario: serve this app with `abm viz`")

Page = scenario_page(os.environ[SCENARIO_VARIABLE])
