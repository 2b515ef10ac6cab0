"""Scenario 4: personality-trait robots foraging on a grid with a rich, dangerous centre."""

from models.foraging.model import ForagingModel

__all__ = ["ForagingModel"]
