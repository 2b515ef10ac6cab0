"""Scenario 1: personality-trait fictitious play in a zero-sum matrix game (sec. 4.2)."""

from models.zero_sum.model import ZeroSumGameModel

__all__ = ["ZeroSumGameModel"]
