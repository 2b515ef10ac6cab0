"""The target-tracking kernel (Algorithm 4, steps 5-16) by one name: what its modules hold,
re-exported for the model, the tests and the notebooks that import it from here.

- models/tracking/layout.py: robot states, table columns, mission counters;
- models/tracking/params.py: the kernel's parameters as one named record (``PARAMS``);
- models/tracking/swarm.py: :class:`Swarm`, the arrays of one swarm;
- models/tracking/sums.py: the exponential and the O(N) neighbour sums (eq. 38), their pair
  terms on one thread or several;
- models/tracking/step.py: one robot's pass and :func:`tracking_step` (steps 5-16);
- models/tracking/mission.py: observation, the mission's events and loop;
- models/tracking/summary.py: the end-of-mission numbers.
"""

from __future__ import annotations

from models.tracking import layout
from models.tracking.layout import *  # noqa: F403 (every state, column and counter)
from models.tracking.mission import (
    AGENT_VALUES,
    OBSERVED,
    active_courage_mean,
    bump_fear,
    counted_step,
    counted_step_at,
    end_mission,
    launch_robot,
    mission_step,
    observe_swarm,
    run_mission,
    step_table,
)  # fmt: skip
from models.tracking.params import PARAMS
from models.tracking.reading import E3_DOT, E3_FIELD, E3_NORM
from models.tracking.step import (
    adapt_traits,
    expected_utilities,
    explore,
    head_home_retrace,
    head_home_straight,
    set_on_simplex,
    shot_probability,
    swarm_step,
    target_field,
    tracking_step,
)  # fmt: skip
from models.tracking.summary import (
    N_SUMMARY,
    S_BEST,
    S_COHESION,
    S_MEAN_ERR,
    S_N_CAPPED,
    S_N_LAUNCHED,
    S_TRAITS,
    mission_summary,
)  # fmt: skip
from models.tracking.sums import (
    KR_SHARED_EXP,
    cooperation_forms,
    cooperation_sums,
    neighbour_gradient,
    pair_worker,
    pooled_sums,
    vexp,
)  # fmt: skip
from models.tracking.swarm import Swarm

#: Names of some of the record's fields under their old slot names (the record is indexed
#: by field name: ``swarm.params[P_TX]`` is ``swarm.params["tx"]``).
P_TX, P_TY, P_TK, P_KT, P_FLOOR_T, P_AR = "tx", "ty", "tk", "kt", "floor_t", "ar"
P_CLIP, P_DELTA_DEN, P_ADDITIVE = "clip", "delta_den", "additive"

#: The layout's names (states, columns, counters), then the kernels'.
__all__ = [name for name in vars(layout) if name.isupper()]
__all__ += [
    "AGENT_VALUES",
    "E3_DOT",
    "E3_FIELD",
    "E3_NORM",
    "KR_SHARED_EXP",
    "N_SUMMARY",
    "OBSERVED",
    "PARAMS",
    "P_ADDITIVE",
    "P_AR",
    "P_CLIP",
    "P_DELTA_DEN",
    "P_FLOOR_T",
    "P_KT",
    "P_TK",
    "P_TX",
    "P_TY",
    "S_BEST",
    "S_COHESION",
    "S_MEAN_ERR",
    "S_N_CAPPED",
    "S_N_LAUNCHED",
    "S_TRAITS",
    "Swarm",
    "active_courage_mean",
    "adapt_traits",
    "bump_fear",
    "cooperation_forms",
    "cooperation_sums",
    "counted_step",
    "counted_step_at",
    "end_mission",
    "expected_utilities",
    "explore",
    "head_home_retrace",
    "head_home_straight",
    "launch_robot",
    "mission_step",
    "mission_summary",
    "neighbour_gradient",
    "observe_swarm",
    "pair_worker",
    "pooled_sums",
    "run_mission",
    "set_on_simplex",
    "shot_probability",
    "step_table",
    "swarm_step",
    "target_field",
    "tracking_step",
    "vexp",
]
