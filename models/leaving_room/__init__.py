"""Scenario 2: three personality robots leaving a room through one door (sec. 4.4)."""

from models.leaving_room.model import BEST_TOTAL_TIME, LeavingRoomModel, fastest_evacuation

__all__ = ["BEST_TOTAL_TIME", "LeavingRoomModel", "fastest_evacuation"]
