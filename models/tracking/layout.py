"""The tracking swarm's array layout: robot states and actions, the columns of its per-robot
tables, the mission's counters and the return codes of the compiled mission loop."""

from __future__ import annotations

# ---- robot states (Swarm.state) ------------------------------------------------------------
WAITING, ACTIVE, RETURNING, HOME = 0, 1, 2, 3
STATE_NAMES = ("waiting", "active", "returning", "home")
#: Swarm.action: no action yet, or the action of the last step.
NO_ACTION, UPHILL, DOWNHILL = 0, 1, 2

#: A returning robot within speed * (1 + HOME_TOL) of the base arrives there (see
#: docs/paper-notes.md, "homecoming tolerance"): outward and homeward legs at unit speed make
#: the distance a whole number up to rounding, so an exact ``dist <= speed`` would move the
#: homecoming by a step on a last-digit difference.
HOME_TOL = 1e-9

# ---- columns of the per-robot float table (Swarm.table) ------------------------------------
C_TRAITS, C_REWARD, C_PREV = 0, 3, 6  # three columns each
C_FMAX, C_PUP, C_PHIGH, C_UTILITY, C_EST_X, C_EST_Y = 9, 10, 11, 12, 13, 14
N_COLUMNS = 15
# ---- columns of the per-robot integer table (Swarm.flags) ----------------------------------
F_STATE, F_ADAPTIVE, F_HAS_PREV, F_ACTED, F_ACTION, F_SHOT, F_ARRIVED, F_MOVED = range(8)
N_FLAGS = 8
# ---- columns of the per-robot mission log (Swarm.log): steps, -1 for none -------------------
L_LAUNCH, L_HOME, L_SHOT, L_CAPPED = range(4)
N_LOG = 4
# ---- the mission's counters, as run_mission reads and leaves them (one int64 vector) -------
M_STEPS, M_LAUNCHED, M_HOME, M_ACTIVE, M_RUNNING, M_TOTAL_TIME = range(6)
M_NEXT_LAUNCH, M_N_LAUNCH, M_MAX_SECONDS, M_COLLECT_EVERY = range(6, 10)
N_MISSION = 10
#: Why run_mission returned: the mission ended or reached the step limit, a retraced track
#: needs more room, or the collector's arrays are full.
RUN_DONE, RUN_TRACK_FULL, RUN_COLLECTOR_FULL = 0, 1, 2
